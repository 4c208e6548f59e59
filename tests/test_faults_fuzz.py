"""Fuzzing of the loaders: the config loader, ``--set`` overrides, the CSV loaders (templates,
markers, wing kinematics) and the fig. 6 manifest.

Whatever the bytes, a loader either returns its result or raises a
:class:`~templatedesign.errors.UserInputError` (exit code 2 with a message); no other exception.
"""

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from templatedesign.config.files import apply_overrides, load_config
from templatedesign.config.schema import validate
from templatedesign.errors import UserInputError

_FUZZ = settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)

_toml_scalars = st.one_of(
    st.integers(-(10**6), 10**6),
    st.floats(allow_nan=True, allow_infinity=True),
    st.booleans(),
    st.text(max_size=12),
)
_keys = st.sampled_from(
    ["preset", "model", "template", "constraints", "weights", "solver", "verify", "k_phi",
     "knots", "min_lift_mg", "ipopt", "max_iter", "kind", "file", "sweep", "zzz"]
)  # fmt: skip
_tables = st.recursive(
    _toml_scalars | st.lists(_toml_scalars, max_size=3),
    lambda inner: st.dictionaries(_keys, inner, max_size=4),
    max_leaves=12,
)


@_FUZZ
@given(text=st.binary(max_size=300))
def test_config_loader_on_any_bytes(tmp_path, text):
    f = tmp_path / "c.toml"
    f.write_bytes(text)
    try:
        raw = load_config(f)
    except UserInputError as exc:
        assert str(f) in str(exc)
        return
    assert isinstance(raw, dict)


@_FUZZ
@given(raw=st.dictionaries(_keys, _tables, max_size=5))
def test_validate_on_any_nested_tables(raw):
    try:
        cfg = validate(raw, source="fuzz.toml")
    except UserInputError as exc:
        assert "fuzz.toml" in str(exc)
        return
    assert cfg.template.knots >= 1


@_FUZZ
@given(sets=st.lists(st.text(max_size=30), max_size=4))
def test_overrides_on_any_text(sets):
    try:
        out = apply_overrides({"preset": "sdab"}, sets)
    except UserInputError:
        return
    assert isinstance(out, dict)


_cells = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-1000, 1000).map(str),
    st.sampled_from(["", "nan", "inf", "-", "x", "1e309", " 1 "]),
)


def _csv(rows, header):
    return "\n".join([",".join(header)] + [",".join(r) for r in rows]) + "\n"


@pytest.fixture(scope="module")
def wing():
    from templatedesign.models import flapping_wing

    return flapping_wing("sdab")


@_FUZZ
@given(
    rows=st.lists(st.lists(_cells, min_size=2, max_size=4), max_size=30),
    header=st.sampled_from([["t", "phi", "psi"], ["t", "phi"], ["time", "phi", "psi"], []]),
    noise=st.binary(max_size=20),
)
def test_measured_template_loader_on_any_csv(tmp_path, wing, rows, header, noise):
    from templatedesign.cycle.template_io import load_template_file

    f = tmp_path / "t.csv"
    f.write_bytes(_csv(rows, header).encode() + noise)
    try:
        tpl = load_template_file(f, wing, knots=16)
    except UserInputError as exc:
        assert str(f) in str(exc)
        return
    assert tpl.knots == 16


@_FUZZ
@given(
    rows=st.lists(st.lists(_cells, min_size=1, max_size=8), max_size=25),
    header=st.sampled_from(
        [["t", "x1", "y1", "x2", "y2"], ["frame", "x", "y"], ["t", "x1", "y1"], ["a"]]
    ),
    noise=st.binary(max_size=20),
)
def test_marker_loaders_on_any_csv(tmp_path, rows, header, noise):
    from templatedesign.models.robobee.data import load_markers, load_poke

    f = tmp_path / "m.csv"
    f.write_bytes(_csv(rows, header).encode() + noise)
    for load in (load_markers, load_poke):
        try:
            load(f)
        except UserInputError:
            pass


@_FUZZ
@given(
    rows=st.lists(st.lists(_cells, min_size=1, max_size=8), max_size=25),
    noise=st.binary(max_size=20),
)
def test_wing_kinematics_loader_on_any_csv(tmp_path, rows, noise):
    from templatedesign.models.robobee.kinematics.markers import load_wing_kinematics

    f = tmp_path / "k.csv"
    header = ["t", "x1", "y1", "x2", "y2", "x3", "y3"]
    f.write_bytes(_csv(rows, header).encode() + noise)
    try:
        load_wing_kinematics(f, frequency_hz=120.0)
    except UserInputError:
        pass


_manifest_keys = st.sampled_from(
    ["tables", "kinematics", "transmission", "pairs", "a", "files", "model", "voltage_codes",
     "181", "voltage_V", "side", "spar_distances_mm", "spar_rest_angles_deg", "frequency_hz",
     "original", "modified", "figure", "authors_wing_length_mm"]
)  # fmt: skip
_manifest_tables = st.recursive(
    _toml_scalars | st.lists(_toml_scalars, max_size=3),
    lambda inner: st.dictionaries(_manifest_keys, inner, max_size=4),
    max_leaves=14,
)


_manifest_entry = st.dictionaries(_manifest_keys, _manifest_tables, max_size=6)
_manifest_sections = st.fixed_dictionaries(
    {},
    optional={
        name: st.dictionaries(st.sampled_from(["a", "b"]), _manifest_entry, max_size=2)
        for name in ("tables", "kinematics", "transmission", "pairs")
    },
)


@_FUZZ
@given(raw=st.dictionaries(_manifest_keys, _manifest_tables, max_size=4) | _manifest_sections)
def test_manifest_loader_on_any_nested_tables(tmp_path, raw):
    import tomllib

    from templatedesign.config.toml_out import dumps
    from templatedesign.reproduce.manifest import Manifest, load_manifest

    f = tmp_path / "m.toml"
    try:
        text = dumps(raw)
        tomllib.loads(text)
    except (TypeError, ValueError):  # not representable as TOML (a list of mixed tables...)
        return
    f.write_text(text)
    try:
        man = load_manifest(f)
    except UserInputError as exc:
        assert str(f) in str(exc)
        return
    assert isinstance(man, Manifest)
