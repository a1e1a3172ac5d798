"""The step registry: declarations are checked against the functions they call."""

from __future__ import annotations

import inspect
import re

import pytest

from mocapcli.pipeline.steps import PARAM_KINDS, REQUIRED, STEPS, Operation, Param, register


def _f(motion, fps, window=3, progress=None):
    return motion


def test_every_registered_step_matches_its_function():
    assert {"trim", "resample", "rotation-order", "scale", "mirror", "convert"} <= set(STEPS)
    for name, step in STEPS.items():
        assert re.fullmatch(r"[a-z][a-z0-9]*(-[a-z0-9]+)*", name), name
        assert step.help, name
        sig = inspect.signature(step.function)
        for p in step.params:
            assert p.kind in PARAM_KINDS
            assert p.name in sig.parameters, (name, p.name)
            fdefault = sig.parameters[p.name].default
            if p.default is not REQUIRED and fdefault is not inspect.Parameter.empty:
                assert p.default == fdefault, (name, p.name)


def test_progress_is_detected():
    step = Operation("x", _f, (Param("motion", "motion"), Param("fps", "float")), "x")
    assert step.takes_progress
    assert step.references == ("motion",)


@pytest.mark.parametrize("params,message", [
    ((Param("motion", "motion"), Param("fsp", "float")), r"has no keyword parameter 'fsp'"),
    ((Param("motion", "motion"),), r"required parameter 'fps' of _f\(\) is not declared"),
    ((Param("motion", "motion"), Param("fps", "float"), Param("window", "int", 4)),
     r"default of 'window' is 4 but _f\(\) has 3"),
    ((Param("motion", "motion"), Param("fps", "float"), Param("fps", "float")),
     r"declares a parameter twice"),
])
def test_bad_declarations_fail_at_registration(params, message):
    with pytest.raises(ValueError, match=message):
        Operation("bad", _f, params, "bad")


def test_motion_param_must_be_a_motion():
    with pytest.raises(ValueError, match="must be of kind 'motion'"):
        Operation("bad", _f, (Param("motion", "str"), Param("fps", "float")), "bad")
    with pytest.raises(ValueError, match="motion_param 'clip' undeclared"):
        Operation("bad", _f, (Param("motion", "motion"), Param("fps", "float")), "bad",
             motion_param="clip")


def test_param_checks():
    with pytest.raises(ValueError, match="unknown parameter kind"):
        Param("x", "vector")
    with pytest.raises(ValueError, match="needs choices"):
        Param("x", "choice")
    with pytest.raises(ValueError, match="must be a Python identifier"):
        Param("max-iter", "int")
    with pytest.raises(ValueError, match="produces must be one of"):
        Operation("bad", _f, (Param("motion", "motion"), Param("fps", "float")), "b", produces="x")


def test_register_twice_is_an_error():
    with pytest.raises(ValueError, match="step 'trim' registered twice"):
        register(STEPS["trim"])
