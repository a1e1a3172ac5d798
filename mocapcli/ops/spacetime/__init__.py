"""Physically based motion transformation (Popovic & Witkin 1999).

Stages: :mod:`.model` (the simplified, centroidal character and its contacts),
:mod:`.fit` (the spacetime problem that reproduces the input), :mod:`.edit` (changed
parameters, re-solved), :mod:`.reconstruct` (the change mapped back onto the full
body). :func:`spacetime_edit` runs them all; :mod:`.spec` validates edit files.
"""

from mocapcli.ops.spacetime.api import SpacetimeResult, list_contacts, spacetime_edit
from mocapcli.ops.spacetime.spec import EditSpec, parse_edit

__all__ = ["spacetime_edit", "list_contacts", "SpacetimeResult", "EditSpec", "parse_edit"]
