"""Which source joint drives which target joint.

Joints are matched through the humanoid roles of each skeleton's rig
(:class:`mocapcli.core.rig.Rig`: built-in tables for the common rigs, structural
heuristics otherwise), the spine and neck joints between them by their fractional
position along the chain (so a 2-joint spine maps onto a 4-joint one), and the
remaining joints by identical names (namespace prefixes stripped). A user map
``{source joint: target joint}`` replaces all of that.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from mocapcli.core.rig import Rig, humanoid_rig, strip_prefix
from mocapcli.core.skeleton import Skeleton
from mocapcli.errors import MotionError

__all__ = ["JointMap", "joint_map", "retarget_map", "complete", "MATCH_MODES"]

#: The automatic correspondences: built-in rig maps plus structure (auto), structure and
#: names only (heuristic), identical names only (names).
MATCH_MODES = ("auto", "heuristic", "names")

#: Spine/neck joints are matched when their chain positions differ by at most this.
_FRACTION_MATCH = 0.25

@dataclass(frozen=True)
class JointMap:
    """Source -> target joint correspondence.

    ``pairs`` are ``(source index, target index)``; ``unmapped_source`` /
    ``unmapped_target`` name the real (non End Site) joints left out; ``rigs`` the
    built-in tables used (``"user map"`` for a given mapping).
    """

    pairs: tuple[tuple[int, int], ...]
    source_rig: Rig | None
    target_rig: Rig | None
    unmapped_source: tuple[str, ...]
    unmapped_target: tuple[str, ...]
    rigs: tuple[str, str]

    def target_of(self) -> dict[int, int]:
        return {t: s for s, t in self.pairs}

    def source_to_target(self) -> dict[int, int]:
        return {s: t for s, t in self.pairs}

    def names(self, source: Skeleton, target: Skeleton) -> dict[str, str]:
        return {source.names[s]: target.names[t] for s, t in self.pairs}


def _match_fractions(src: Sequence[int], sf: Sequence[float], tgt: Sequence[int],
                     tf: Sequence[float]) -> list[tuple[int, int]]:
    """Greedy order-keeping match of chain joints by fractional position."""
    cand = sorted((abs(a - b), i, k) for i, a in enumerate(sf) for k, b in enumerate(tf)
                  if abs(a - b) <= _FRACTION_MATCH)
    used_s: set[int] = set()
    used_t: set[int] = set()
    out: list[tuple[int, int]] = []
    for _, i, k in cand:
        if i in used_s or k in used_t:
            continue
        # Keep the order along the chain.
        if any((i < i2) != (k < k2) for i2, k2 in out):
            continue
        used_s.add(i)
        used_t.add(k)
        out.append((i, k))
    return [(src[i], tgt[k]) for i, k in sorted(out)]


def _real(sk: Skeleton) -> list[int]:
    return [j for j in range(sk.n_joints) if not sk.end_sites[j]]


def joint_map(source: Skeleton, target: Skeleton,
              mapping: str | Mapping[str, str | None] = "auto") -> JointMap:
    """Match source joints to target joints.

    ``mapping``: ``"auto"`` (built-in rig tables, then structure, then identical names),
    ``"heuristic"`` (structure and names only), ``"names"`` (identical names only), or a
    mapping ``{source joint name: target joint name or None}`` (a user map: only its
    pairs are used).
    """
    if isinstance(mapping, Mapping):
        pairs: list[tuple[int, int]] = []
        seen_t: dict[int, str] = {}
        for s_name, t_name in mapping.items():
            s = source.joint_index(str(s_name)) if source.has_joint(str(s_name)) else None
            if s is None:
                raise MotionError(f"joint map: source has no joint {s_name!r}")
            if t_name is None:
                continue
            if not target.has_joint(str(t_name)):
                raise MotionError(f"joint map: target has no joint {t_name!r} "
                                  f"(mapped from {s_name!r})")
            t = target.joint_index(str(t_name))
            if t in seen_t:
                raise MotionError(f"joint map: target joint {t_name!r} is mapped from both "
                                  f"{seen_t[t]!r} and {s_name!r}")
            seen_t[t] = s_name
            pairs.append((s, t))
        src_rig = _try_rig(source, "auto")
        tgt_rig = _try_rig(target, "auto")
        return _finish(source, target, pairs, src_rig, tgt_rig, ("user map", "user map"))
    mode = str(mapping)
    if mode not in MATCH_MODES:
        raise MotionError(f"joint map must be {', '.join(MATCH_MODES)} or a mapping, got "
                          f"{mode!r}")
    pairs = []
    src_rig = tgt_rig = None
    if mode != "names":
        family = "auto" if mode == "auto" else "heuristic"
        src_rig, tgt_rig = humanoid_rig(source, family), humanoid_rig(target, family)
        sr, tr = src_rig.all_roles(), tgt_rig.all_roles()
        for role, s in sr.items():
            if role in tr:
                pairs.append((s, tr[role]))
        pairs += _match_fractions(src_rig.spine, src_rig.spine_fraction,
                                  tgt_rig.spine, tgt_rig.spine_fraction)
        pairs += _match_fractions(src_rig.neck, src_rig.neck_fraction,
                                  tgt_rig.neck, tgt_rig.neck_fraction)
    used_s = {s for s, _ in pairs}
    used_t = {t for _, t in pairs}
    tindex: dict[str, int] = {}
    for j in _real(target):
        tindex.setdefault(strip_prefix(target.names[j]), j)
    for s in _real(source):
        if s in used_s:
            continue
        same_name = tindex.get(strip_prefix(source.names[s]))
        if same_name is not None and same_name not in used_t:
            pairs.append((s, same_name))
            used_s.add(s)
            used_t.add(same_name)
    rigs = (src_rig.family if src_rig else "names", tgt_rig.family if tgt_rig else "names")
    return _finish(source, target, pairs, src_rig, tgt_rig, rigs)


def _try_rig(sk: Skeleton, family: str) -> Rig | None:
    try:
        return humanoid_rig(sk, family)
    except MotionError:
        return None


def _finish(source, target, pairs, src_rig, tgt_rig, rigs) -> JointMap:
    # Drop pairs whose target is driven twice (keep the first) and End Sites.
    seen, clean = set(), []
    for s, t in pairs:
        if t in seen or source.end_sites[s] or target.end_sites[t]:
            continue
        seen.add(t)
        clean.append((int(s), int(t)))
    clean.sort(key=lambda p: p[1])
    used_s = {s for s, _ in clean}
    used_t = {t for _, t in clean}
    return JointMap(tuple(clean), src_rig, tgt_rig,
                    tuple(source.names[j] for j in _real(source) if j not in used_s),
                    tuple(target.names[j] for j in _real(target) if j not in used_t), rigs)


def retarget_map(src: Skeleton, tgt: Skeleton, mapping, same_rig: bool) -> JointMap:
    """The correspondence :func:`~mocapcli.ops.retarget.retarget` uses: :func:`joint_map`,
    except that a rig retargeted onto itself (``same_rig``) with ``"auto"`` maps every
    joint to itself."""
    if same_rig and isinstance(mapping, str) and mapping == "auto":
        # Same joints: map by name (the roles are still needed for the stance).
        pairs = [(j, j) for j in _real(src)]
        s_rig = humanoid_rig(src)
        t_rig = humanoid_rig(tgt)
        return _finish(src, tgt, pairs, s_rig, t_rig, (s_rig.family, t_rig.family))
    return joint_map(src, tgt, mapping)


def complete(jm: JointMap, target: Skeleton) -> bool:
    """True when every real target joint is driven (the same rig mapped onto itself)."""
    return not jm.unmapped_target and len(jm.pairs) == target.n_joints - int(
        target.end_sites.sum())
