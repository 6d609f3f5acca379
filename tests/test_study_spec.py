"""The study schema at its boundaries: every form of a drawn number, every limit just
inside and just beyond, method names and options, duplicate labels, the config hash,
default names, and the file positions of each error."""

import pytest

from routeplan.analysis.study.spec import (
    CountSpec,
    EndpointsSpec,
    GeneratorSpec,
    NoFlyGenSpec,
    PlacementSpec,
    PowerSpec,
    RealRangeSpec,
    loads_study,
    study_from_dict,
)
from routeplan.errors import ScenarioError

BASE = "trials: 3\nseed: 1\nmethods: [{name: straight}]\n"


def _issues(text, source="s.yaml"):
    with pytest.raises(ScenarioError) as info:
        loads_study(text, source)
    return [(i.field, i.line, i.column, i.message) for i in info.value.issues]


@pytest.mark.parametrize("value, ok", [
    (5, True), ({"choices": [1, 4]}, True), ({"min": 2, "max": 2}, True), ({"min": 1, "max": 9, "scale": "log"}, True),
    ({"min": 3, "max": 2}, False), ({"min": 0, "max": 5, "scale": "log"}, False), ({"min": 2}, False),
    ({"choices": [3], "min": 1, "max": 4}, False), ({"choices": []}, False), (True, False), (-1, False),
    (100_000, True), (100_001, False), ({"min": 1, "max": 2, "scale": "cubic"}, False),
])
def test_count_forms(value, ok):
    if ok:
        spec = CountSpec.model_validate(value)
        if isinstance(value, int):
            assert spec.choices == [value]
    else:
        with pytest.raises(ValueError):
            CountSpec.model_validate(value)


def said(text):
    import re

    return re.escape(text)


def test_count_messages():
    for value, says in (({"min": 3, "max": 2}, "min (3) is larger than max (2)"),
                        ({"min": 0, "max": 5, "scale": "log"}, "a log scale needs min >= 1"),
                        ({"min": 2}, "give a number, choices, or both min and max"),
                        ({"choices": [3], "min": 1}, "give either choices or min/max, not both")):
        with pytest.raises(ValueError, match=said(says)):
            CountSpec.model_validate(value)


@pytest.mark.parametrize("value, low, high", [(0.3, 0.3, 0.3), ([0.1, 0.4], 0.1, 0.4), ({"low": 0, "high": 2}, 0, 2),
                                              (0, 0, 0)])
def test_real_ranges(value, low, high):
    spec = RealRangeSpec.model_validate(value)
    assert (spec.low, spec.high) == (low, high)


@pytest.mark.parametrize("value", [[0.4, 0.1], -0.1, [0.1], [0, float("inf")], True])
def test_real_ranges_refused(value):
    with pytest.raises(ValueError):
        RealRangeSpec.model_validate(value)


def test_powers_and_placements():
    assert PowerSpec.model_validate(2.5).distribution == "constant" and PowerSpec.model_validate(2.5).value == 2.5
    assert PowerSpec.model_validate({"distribution": "uniform", "low": 1, "high": 1}).high == 1
    for bad in ({"distribution": "uniform", "low": 2, "high": 1}, 0.0, {"distribution": "gamma"},
                {"distribution": "lognormal", "sigma": -0.1}, {"value": float("nan")}):
        with pytest.raises(ValueError):
            PowerSpec.model_validate(bad)
    assert PowerSpec.model_validate({"distribution": "lognormal", "low": 2, "high": 1}).low == 2  # unused bounds
    for bad in ({"kind": "grid"}, {"clusters": 0}, {"spread": 0}, {"jitter": -0.01}, {"clusters": 2.0}):
        with pytest.raises(ValueError):
            PlacementSpec.model_validate(bad)
    assert PlacementSpec.model_validate({"jitter": 0}).jitter == 0


@pytest.mark.parametrize("model, field, inside, beyond", [
    (EndpointsSpec, "clearance", 0.499, 0.5), (EndpointsSpec, "min_separation", 1.2, 1.2000001),
    (EndpointsSpec, "margin", 0.0, -1e-9), (NoFlyGenSpec, "radius", 0.3, 0.3000001),
    (NoFlyGenSpec, "vertices", 32, 33), (NoFlyGenSpec, "vertices", 3, 2), (EndpointsSpec, "min_separation", 1e-9, 0.0),
    (GeneratorSpec, "passive_fraction", 1.0, 1.0000001), (GeneratorSpec, "bounds_margin", 0.0, -1e-9),
    (GeneratorSpec, "density", 1e-9, 0.0), (GeneratorSpec, "side", 1e-9, 0.0),
])
def test_generator_limits(model, field, inside, beyond):
    assert getattr(model.model_validate({field: inside}), field) == inside
    with pytest.raises(ValueError):
        model.model_validate({field: beyond})


def test_density_or_side_not_both():
    with pytest.raises(ValueError, match="give density or side, not both"):
        GeneratorSpec.model_validate({"density": 1.0, "side": 5.0})


def test_study_limits_and_positions():
    assert loads_study(BASE).trials == 3
    got = _issues("trials: 0\nseed: -1\ntimeout: 0\nbatch_size: 0\nmethods: []\nextra: 1\n")
    fields = [f for f, *_ in got]
    assert fields == ["trials", "seed", "timeout", "batch_size", "methods", "extra"]  # sorted by line
    assert [(line, col) for _, line, col, _ in got] == [(1, 9), (2, 7), (3, 10), (4, 13), (5, 10), (6, 1)]
    assert all(m for *_, m in got)
    assert _issues("- 1\n- 2\n") == [("", 1, 1, "a study must be a YAML mapping (key: value pairs)")]
    assert loads_study(BASE + "batch_size: 1\ntimeout: 0.5\n").batch_size == 1


def test_method_names_options_and_labels():
    got = _issues("trials: 3\nseed: 1\nmethods:\n  - {name: straight}\n  - {name: warp}\n"
                  "  - {name: refined, options: {k: 0, wings: 2}}\n  - {name: straight}\n"
                  "  - {name: grid, label: straight}\n")
    by = {f: (line, col, m) for f, line, col, m in got}
    assert by["methods[1].name"][2].startswith("unknown method 'warp'; choose from ") and by["methods[1].name"][0] == 5
    assert "unknown option for refined; it takes " in by["methods[2].options.wings"][2]
    assert by["methods[2].options.wings"][:2] == (6, 37)  # the option's key
    assert "methods[2].options.k" in by
    assert by["methods[3].name"][2] == "duplicate method label 'straight' (also methods[0]); give each a label"
    assert by["methods[4].label"][2].startswith("duplicate method label 'straight'")
    ok = loads_study("trials: 3\nseed: 1\nmethods: [{name: refined, options: {verify: true}}, "
                     "{name: refined, label: fast, options: {k: 2}}]\n")
    assert ok.labels == ["refined", "fast"]
    # method problems are reported even when another part fails
    both = _issues("trials: 0\nseed: 1\nmethods: [{name: warp}]\n")
    assert [f for f, *_ in both] == ["trials", "methods[0].name"]


def test_config_hash_names_and_dicts():
    a = loads_study(BASE, "dir/pruning.yaml")
    assert a.name == "pruning" and loads_study(BASE).name == "study"
    assert loads_study("name: mine\n" + BASE, "x.yaml").name == "mine"
    same = loads_study(BASE.replace("trials: 3", "trials: 30") + "batch_size: 4\nname: other\n")
    assert same.config_hash() == a.config_hash()  # trials, batch size and name may change on --resume
    for change in ("seed: 2", "timeout: 30"):
        other = loads_study(BASE.replace("seed: 1", change) if change.startswith("seed") else BASE + change + "\n")
        assert other.config_hash() != a.config_hash()
    d = study_from_dict({"trials": 2, "seed": 0, "methods": [{"name": "straight"}]})
    assert d.name == "study" and study_from_dict({"trials": 2, "seed": 0, "methods": [{"name": "straight"}]},
                                                 name="n").name == "n"
    assert study_from_dict({"name": "x", "trials": 2, "seed": 0, "methods": [{"name": "straight"}]}).name == "x"
    assert a.config()["generator"]["threats"] == {"choices": [20], "min": None, "max": None, "scale": "linear"}


def test_types_are_strict_where_they_count():
    from routeplan.analysis.study.spec import EndpointsSpec, NoFlyGenSpec, PowerSpec

    assert PowerSpec.model_validate({"distribution": "lognormal", "mean": 1}).mean == 1.0  # an integer mean is a mean
    assert type(PowerSpec.model_validate({"distribution": "lognormal", "mean": 1}).mean) is float
    for bad in (float("nan"), float("inf")):
        with pytest.raises(ValueError):
            EndpointsSpec.model_validate({"clearance": bad})
    for bad in (5.0, "5", True):
        with pytest.raises(ValueError):
            NoFlyGenSpec.model_validate({"vertices": bad})
    assert loads_study("trials: 1\nseed: 0\nmethods: [{name: straight}]\n").trials == 1  # one trial is a study
    for seed in ("3.0", '"3"', "true"):
        got = _issues(f"trials: 2\nseed: {seed}\nmethods: [{{name: straight}}]\n")
        assert [f for f, *_ in got] == ["seed"]
    for trials in ("2.0", '"2"'):
        assert [f for f, *_ in _issues(f"trials: {trials}\nseed: 1\nmethods: [{{name: straight}}]\n")] == ["trials"]


def test_a_quoted_number_is_read_as_a_number_where_reals_are_lax():
    from routeplan.analysis.study.spec import PowerSpec

    assert PowerSpec.model_validate({"distribution": "lognormal", "mean": "0.5"}).mean == 0.5
    with pytest.raises(ValueError):
        PowerSpec.model_validate({"distribution": "lognormal", "mean": "half"})
