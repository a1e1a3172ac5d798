"""Spec parsing and validation: safety limits, YAML typing, parameters, references, order."""

from __future__ import annotations

import dataclasses
import textwrap
import time
from pathlib import Path

import pytest
from pipeline_support import write_body, write_spec

from mocapcli.errors import SpecError
from mocapcli.io import yamlfile
from mocapcli.pipeline import spec as specmod
from mocapcli.pipeline.spec import DataFile, FileRef, Ref, load_spec, parse_spec
from mocapcli.pipeline.steps import STEPS, Operation, Param, register

# A billion-laughs document must be refused long before it could be expanded; a
# second is generous on a slow CI machine and far below what expanding would take.
BOMB_SECONDS = 1.0


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    write_body(tmp_path / "walk.bvh", 40, seed=2)
    write_body(tmp_path / "clips/a.bvh", 30, seed=3)
    write_body(tmp_path / "clips/b.bvh", 30, seed=4)
    return tmp_path


def parse(folder: Path, text: str, overrides=()) -> specmod.Spec:
    return parse_spec(textwrap.dedent(text).lstrip("\n"), source="s.yaml", base_dir=folder,
                      overrides=overrides)


def _report_only(motion):
    return {"frames": motion.n_frames}


def _uses_everything(motion, others, named, target, table, label="x"):
    return motion


@pytest.fixture
def extra_steps():
    added = [
        register(Operation("test-count", _report_only, (Param("motion", "motion"),),
                      "count frames", produces="report")),
        register(Operation("test-kinds", _uses_everything, (
            Param("motion", "motion"), Param("others", "motions"),
            Param("named", "named_motions"), Param("target", "skeleton"),
            Param("table", "data"), Param("label", "str", "x")), "all kinds")),
    ]
    yield
    for step in added:
        del STEPS[step.name]


# ------------------------------------------------------------------------ safety

def test_alias_bomb_is_refused_while_composing(folder):
    lines = ["version: 1", "a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    for i in range(1, 10):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]")
    text = "\n".join(lines) + "\n"
    start = time.perf_counter()
    with pytest.raises(SpecError, match=r"expands to more than 1,000,000 values through "
                                        r"aliases \(an alias bomb\?\)") as err:
        parse_spec(text, source="bomb.yaml", base_dir=folder)
    assert time.perf_counter() - start < BOMB_SECONDS
    assert err.value.line == 7  # a5: 10**6 x's plus the lists holding them
    assert str(err.value).startswith("bomb.yaml:7: ")


def test_alias_that_contains_itself(folder):
    with pytest.raises(SpecError, match=r"alias \*loop refers to a collection that contains it"):
        parse_spec("version: 1\nx: &loop [1, *loop]\n", source="s.yaml", base_dir=folder)


def test_too_many_aliases(folder):
    text = "version: 1\nv: &v 1\nl: [" + ", ".join(["*v"] * (specmod.MAX_ALIASES + 1)) + "]\n"
    with pytest.raises(SpecError, match="more than 1000 aliases"):
        parse_spec(text, source="s.yaml", base_dir=folder)


def test_too_deep(folder):
    text = "version: 1\nx: " + "[" * (specmod.MAX_DEPTH + 1) + "]" * (specmod.MAX_DEPTH + 1)
    with pytest.raises(SpecError, match="nested more than 64 levels deep"):
        parse_spec(text + "\n", source="s.yaml", base_dir=folder)


def test_spec_over_the_size_limit(folder):
    spec = folder / "big.yaml"
    spec.write_text("version: 1\n" + "#" * specmod.MAX_SPEC_BYTES + "\n")
    with pytest.raises(SpecError, match=r"larger than 1024 KiB") as err:
        load_spec(str(spec))
    assert err.value.path == str(spec)


def test_spec_at_the_size_limit_is_read(folder, monkeypatch):
    monkeypatch.setattr(specmod, "MAX_SPEC_BYTES", 4096)  # the same boundary, cheaper to scan
    body = "version: 1\ninputs: {walk: walk.bvh}\noutputs: {walk: w.bvh}\n"
    text = body + "#" * (specmod.MAX_SPEC_BYTES - len(body) - 1) + "\n"
    assert len(text.encode()) == specmod.MAX_SPEC_BYTES
    spec = folder / "edge.yaml"
    spec.write_text(text)
    assert load_spec(str(spec)).outputs[0].path == "w.bvh"
    spec.write_text(text + "#")
    with pytest.raises(SpecError, match="larger than 4 KiB"):
        load_spec(str(spec))


def test_not_utf8(folder):
    spec = folder / "s.yaml"
    spec.write_bytes(b"version: 1\ndescription: caf\xe9\n")
    with pytest.raises(SpecError, match="not UTF-8 text") as err:
        load_spec(str(spec))
    assert err.value.line == 2


def test_legit_anchors_and_merge_keys(folder):
    spec = parse(folder, """
        version: 1
        inputs: {walk: walk.bvh}
        steps:
          - id: a
            op: convert
            with: &common {fps: 20, mirror_axis: z}
          - id: b
            op: convert
            with: {<<: *common, fps: 10}
        outputs: {b: b.bvh}
        """)
    assert spec.step("a").kwargs()["fps"] == 20.0
    assert spec.step("b").kwargs() == {"motion": Ref("a"), "trim": None, "fps": 10.0,
                                       "scale_factor": None, "mirror_axis": "z", "order": None}


# ------------------------------------------------------------------------ typing

def test_str_parameters_keep_the_text_as_written(folder):
    # YAML 1.1 reads 1:30 as the sexagesimal integer 90; a frame range means the text.
    spec = parse(folder, """
        version: 1
        inputs: {walk: walk.bvh}
        steps:
          - {id: a, op: convert, with: {trim: 1:30}}
        outputs: {a: a.bvh}
        """)
    assert spec.step("a").kwargs()["trim"] == "1:30"


def test_float_written_without_a_dot(folder):
    spec = parse(folder, """
        version: 1
        inputs: {walk: walk.bvh}
        steps:
          - {id: a, op: scale, with: {factor: 1e-2}}
        outputs: {a: a.bvh}
        """)
    assert spec.step("a").kwargs()["factor"] == 0.01


def test_bool_is_not_a_number(folder):
    with pytest.raises(SpecError, match="factor must be a number, got true"):
        parse(folder, """
            version: 1
            inputs: {walk: walk.bvh}
            steps:
              - {id: a, op: scale, with: {factor: true}}
            outputs: {a: a.bvh}
            """)


def test_choices_match_case_insensitively(folder):
    spec = parse(folder, """
        version: 1
        inputs: {walk: walk.bvh}
        steps:
          - {id: a, op: rotation-order, with: {order: zxy}}
        outputs: {a: a.bvh}
        """)
    assert spec.step("a").kwargs()["order"] == "ZXY"


def test_dates_are_text(folder):
    spec = parse(folder, """
        version: 1
        description: 2024-05-01
        inputs: {walk: walk.bvh}
        outputs: {walk: w.bvh}
        """)
    assert spec.description == "2024-05-01"


def test_null_for_optional_parameter(folder):
    spec = parse(folder, """
        version: 1
        inputs: {walk: walk.bvh}
        steps:
          - {id: a, op: trim, with: {end: null}}
        outputs: {a: a.bvh}
        """)
    assert spec.step("a").kwargs()["end"] is None


# -------------------------------------------------------------------- parameters

def test_parameter_substitution(folder):
    spec = parse(folder, """
        version: 1
        params: {rate: 25, tag: v2}
        inputs: {walk: walk.bvh}
        steps:
          - {id: a, op: resample, with: {fps: $rate}}
        outputs:
          a: "out_${tag}/a_$rate.$$x.bvh"
        """)
    assert spec.step("a").kwargs()["fps"] == 25.0
    assert spec.outputs[0].path == "out_v2/a_25.$x.bvh"
    assert spec.params == (("rate", 25), ("tag", "v2"))


def test_parameter_default_cannot_use_parameters(folder):
    with pytest.raises(SpecError, match="a default cannot use other parameters") as err:
        parse(folder, """
            version: 1
            params:
              a: 1
              b: $a
            inputs: {walk: walk.bvh}
            outputs: {walk: w.bvh}
            """)
    assert err.value.line == 4


def test_list_parameter_inside_text(folder):
    with pytest.raises(SpecError, match=r"\$xs is a list and cannot be put inside text"):
        parse(folder, """
            version: 1
            params: {xs: [1, 2]}
            inputs: {walk: walk.bvh}
            outputs: {walk: "w$xs.bvh"}
            """)


def test_set_creates_the_with_mapping(folder):
    spec = parse(folder, """
        version: 1
        inputs: {walk: walk.bvh}
        steps:
          - {id: m, op: mirror}
        outputs: {m: m.bvh}
        """, overrides=["steps.m.with.axis=y"])
    assert spec.step("m").kwargs()["axis"] == "y"
    assert spec.overrides == ("steps.m.with.axis=y",)


def test_set_replaces_an_input(folder):
    spec = parse(folder, """
        version: 1
        inputs: {walk: walk.bvh}
        outputs: {walk: w.bvh}
        """, overrides=["inputs.walk=clips/a.bvh"])
    assert spec.input("walk").path == "clips/a.bvh"


# -------------------------------------------------------------------- references

def test_default_motion_is_the_previous_step_then_the_first_input(folder):
    spec = parse(folder, """
        version: 1
        inputs: {walk: walk.bvh, other: clips/a.bvh}
        steps:
          - {id: a, op: mirror}
          - {id: b, op: mirror}
          - {id: c, op: mirror, with: {motion: other}}
          - {id: d, op: mirror}
        outputs: {d: d.bvh}
        """)
    motions = {s.id: s.kwargs()["motion"] for s in spec.steps}
    assert motions == {"a": Ref("walk"), "b": Ref("a"), "c": Ref("other"), "d": Ref("c")}


def test_report_steps_are_skipped_by_the_default_motion(folder, extra_steps):
    spec = parse(folder, """
        version: 1
        inputs: {walk: walk.bvh}
        steps:
          - {id: a, op: mirror}
          - {id: n, op: test-count}
          - {id: b, op: mirror}
        outputs:
          b: b.bvh
          n: n.json
        """)
    assert spec.step("b").kwargs()["motion"] == Ref("a")
    assert spec.outputs[1].report


def test_report_step_is_not_a_motion(folder, extra_steps):
    with pytest.raises(SpecError, match="step 'n' produces a report, not a motion") as err:
        parse(folder, """
            version: 1
            inputs: {walk: walk.bvh}
            steps:
              - {id: n, op: test-count}
              - {id: b, op: mirror, with: {motion: n}}
            outputs: {b: b.bvh}
            """)
    assert err.value.line == 5


def test_report_must_be_json(folder, extra_steps):
    with pytest.raises(SpecError, match=r"a step report is written as .json, not .bvh") as err:
        parse(folder, """
            version: 1
            inputs: {walk: walk.bvh}
            steps:
              - {id: n, op: test-count}
            outputs:
              n: n.bvh
            """)
    assert err.value.line == 6


def test_forward_references_run_in_dependency_order(folder):
    spec = parse(folder, """
        version: 1
        inputs: {walk: walk.bvh}
        steps:
          - {id: late, op: mirror, with: {motion: early}}
          - {id: other, op: scale, with: {motion: walk, factor: 2}}
          - {id: early, op: trim, with: {motion: walk, end: 10}}
        outputs: {late: l.bvh}
        """)
    assert [s.id for s in spec.steps] == ["early", "late", "other"]
    assert spec.step("late").depends == ("early",)


def test_every_kind_of_reference(folder, extra_steps):
    (folder / "table.yaml").write_text("keys: [1, 2.5, x]\n")
    spec = parse(folder, """
        version: 1
        inputs: {walk: walk.bvh}
        steps:
          - id: k
            op: test-kinds
            with:
              others: [walk, "clips/*.bvh"]
              named: clips/b.bvh
              target: clips/a.bvh
              table: table.yaml
        outputs: {k: k.bvh}
        """)
    kw = spec.step("k").kwargs()
    assert kw["others"] == (Ref("walk"), FileRef("clips/a.bvh"), FileRef("clips/b.bvh"))
    assert kw["named"] == (FileRef("clips/b.bvh"),)
    assert kw["target"] == FileRef("clips/a.bvh")
    assert isinstance(kw["table"], DataFile)
    assert kw["table"].value == {"keys": [1, 2.5, "x"]}
    assert spec.files == ("clips/a.bvh", "clips/b.bvh")
    assert [d.path for d in spec.data_files] == ["table.yaml"]


def test_missing_referenced_file(folder, extra_steps):
    with pytest.raises(SpecError, match=r"target: no such file 'clips/zz.bvh'") as err:
        parse(folder, """
            version: 1
            inputs: {walk: walk.bvh}
            steps:
              - id: k
                op: test-kinds
                with:
                  others: [walk]
                  named: [walk]
                  table: {a: 1}
                  target: clips/zz.bvh
            outputs: {k: k.bvh}
            """)
    assert err.value.line == 10


def test_bad_data_file_is_a_spec_error_naming_that_file(folder, extra_steps):
    (folder / "table.yaml").write_text("keys: [1, 2\n")
    with pytest.raises(SpecError) as err:
        parse(folder, """
            version: 1
            inputs: {walk: walk.bvh}
            steps:
              - {id: k, op: test-kinds, with: {others: walk, named: walk, target: walk,
                                               table: table.yaml}}
            outputs: {k: k.bvh}
            """)
    assert err.value.path == "table.yaml"
    assert err.value.line == 2


def test_glob_input(folder):
    spec = parse(folder, """
        version: 1
        inputs:
          clip: {glob: "clips/*.bvh"}
        steps: [{id: m, op: mirror}]
        outputs: {m: m.bvh}
        """)
    assert spec.batch_input.matches == ("clips/a.bvh", "clips/b.bvh")
    one = spec.with_input("clip", str(folder / "clips/b.bvh"))
    assert one.batch_input is None
    assert one.input("clip").path == "clips/b.bvh"


def test_spec_is_frozen(folder):
    spec = parse(folder, """
        version: 1
        inputs: {walk: walk.bvh}
        outputs: {walk: w.bvh}
        """)
    with pytest.raises(dataclasses.FrozenInstanceError):
        spec.outputs = ()  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        spec.inputs[0].path = "x"  # type: ignore[misc]


def test_relative_to_the_spec_not_the_current_folder(folder, monkeypatch, tmp_path_factory):
    spec = write_spec(folder / "deep/er", """
        version: 1
        inputs: {walk: ../../walk.bvh}
        outputs: {walk: w.bvh}
        """)
    monkeypatch.chdir(tmp_path_factory.mktemp("elsewhere"))
    loaded = load_spec(str(spec))
    assert loaded.input("walk").path == "../../walk.bvh"
    assert loaded.resolve(loaded.input("walk").path).resolve() == (folder / "walk.bvh").resolve()


def test_long_chain_orders_without_recursion(folder):
    n = 1500  # deeper than Python's default recursion limit
    steps = "\n".join(f"  - {{id: s{i}, op: mirror, with: {{motion: s{i + 1}}}}}"
                      for i in range(n - 1))
    text = (f"version: 1\ninputs: {{walk: walk.bvh}}\nsteps:\n{steps}\n"
            f"  - {{id: s{n - 1}, op: mirror, with: {{motion: walk}}}}\noutputs: {{s0: a.bvh}}\n")
    spec = parse_spec(text, source="s.yaml", base_dir=folder)
    assert [s.id for s in spec.steps] == [f"s{i}" for i in reversed(range(n))]
    looped = text.replace("{motion: walk}", "{motion: s0}")
    with pytest.raises(SpecError, match=r"cycle: s0 -> s1499 -> s1498 -> s1497 -> \.\.\. -> "
                                        r"s3 -> s2 -> s1 -> s0 \(1500 steps\)") as err:
        parse_spec(looped, source="s.yaml", base_dir=folder)
    assert err.value.line == n + 3


def test_c_and_python_parsers_read_specs_alike(folder, monkeypatch):
    text = textwrap.dedent("""
        version: 1
        params: {rate: 25, when: 2024-01-02}
        inputs:
          walk: 'walk.bvh'
        steps:
          - id: a
            op: convert
            with: &w {trim: 1:30, fps: $rate}
          - {id: b, op: convert, with: {<<: *w, scale_factor: 1e-2, mirror_axis: "x"}}
        outputs:
          b: {path: "b_${rate}.bvh", precision: 0x4}
        """).lstrip()

    def items(item):
        if isinstance(item.value, dict):
            return {k: (v.line, v.kline, items(v)) for k, v in item.value.items()}
        if isinstance(item.value, list):
            return [items(v) for v in item.value]
        return (item.value, item.text, item.plain_scalar, item.line)

    fast = items(yamlfile.compose(text, "s.yaml"))
    fast_spec = parse(folder, text)

    assert yamlfile._Loader is not yamlfile._PyLoader
    monkeypatch.setattr(yamlfile, "_Loader", yamlfile._PyLoader)
    assert items(yamlfile.compose(text, "s.yaml")) == fast
    assert parse(folder, text) == dataclasses.replace(fast_spec)
    assert fast_spec.step("b").kwargs()["scale_factor"] == 0.01
    assert fast_spec.outputs[0].precision == 4


# ----------------------------------------------------------- data validators

@pytest.mark.parametrize("op, with_, line, message", [
    ("spacetime-edit", "{edit: {gravity: -1.62}}", 6, "edit.gravity: must be positive"),
    ("spacetime-edit", "{edit: {gravty: 1.62}}", 6, "gravty"),
    ("warp", "{time_keys: [[0, 0], [1, 2], [0.5, 3]]}", 6, "time_keys"),
    ("warp", "{keys: [42]}", 6, "keys[0]"),
    ("retarget-ik", "{scale_bones: [LeftLeg]}", 6, "JOINT=FACTOR"),
])
def test_data_parameters_are_checked_before_running(folder, op, with_, line, message):
    # A bad edit or keys document is reported at its spec line while the spec is
    # validated, not when its step runs.
    text = f"""
        version: 1
        inputs: {{walk: walk.bvh}}
        steps:
          - id: s
            op: {op}
            with: {with_}
        outputs: {{s: out.bvh}}
        """
    with pytest.raises(SpecError) as err:
        parse(folder, text)
    assert f"s.yaml:{line}:" in str(err.value)  # the line of `with`
    assert message in str(err.value)


def test_data_file_parameters_are_checked_too(folder):
    (folder / "edit.yaml").write_text("gravity: 0\n")
    with pytest.raises(SpecError, match=r"s.yaml:6: .*edit \(edit.yaml\): .*gravity"):
        parse(folder, """
            version: 1
            inputs: {jump: walk.bvh}
            steps:
              - id: moon
                op: spacetime-edit
                with: {edit: edit.yaml}
            outputs: {moon: out.bvh}
            """)


def test_load_yaml_lines_gives_every_key_path_its_line(tmp_path):
    from mocapcli.pipeline.spec import load_yaml_lines

    path = tmp_path / "edit.yaml"
    path.write_text("gravity: 1.62\nfootprints:\n  - index: 3\n    move: [0, 0.2]\n"
                    "  - index: 5\n")
    data, lines = load_yaml_lines(str(path), root="edit")
    assert data == {"gravity": 1.62, "footprints": [{"index": 3, "move": [0, 0.2]},
                                                    {"index": 5}]}
    assert lines["edit.gravity"] == 1 and lines["edit.footprints"] == 2
    assert lines["edit.footprints[0]"] == 3 and lines["edit.footprints[0].move"] == 4
    assert lines["edit.footprints[0].move[1]"] == 4 and lines["edit.footprints[1].index"] == 5
    path.write_text("")
    assert load_yaml_lines(str(path)) == (None, {})
