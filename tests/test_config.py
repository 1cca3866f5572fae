import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from reclaim.config import EstimatorConfig, GapConfig, load_config
from reclaim.errors import ConfigError, InputError


def test_defaults_have_descriptions():
    rows = EstimatorConfig.describe()
    assert len(rows) > 60
    missing = [k for k, _, d in rows if not d and k != "concurrent"]
    assert not missing, missing


def test_thesis_defaults():
    cfg = EstimatorConfig()
    assert cfg.gaps.sor_k == 150
    assert cfg.gaps.dbscan_eps_m == 0.006
    assert (cfg.gaps.min_volume_cm3, cfg.gaps.max_volume_cm3) == (0.1, 50.0)
    assert cfg.gaps.hdbscan_min_cluster_size == 15
    # one shipped classifier, its validated threshold; the thesis' two-model rule is a configuration
    assert cfg.screws.weights is None and cfg.screws.detector_threshold is None
    thesis = cfg.with_overrides(["screws.ensemble_weights=[1.2, 0.8]", "screws.detector_threshold=0.4"])
    assert thesis.screws.ensemble_weights == [1.2, 0.8]


def test_yaml_round_trip(tmp_path):
    cfg = EstimatorConfig().with_overrides(["gaps.sor_k=40", "screws.dp=1.5", "gaps.threshold=0.012"])
    p = tmp_path / "c.yaml"
    p.write_text(cfg.to_yaml())
    assert load_config(p) == cfg
    assert load_config(p).gaps.threshold == 0.012


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ({"gapz": {}}, "did you mean 'gaps'"),
        ({"gaps": {"dbscan_ep": 1}}, "did you mean 'dbscan_eps_m'"),
        ({"gaps": {"sor_k": 0}}, r"gaps.sor_k"),
        ({"gaps": {"clustering": "spectral"}}, "clustering"),
        ({"gaps": 3}, "valid dictionary"),
        (["gaps"], "expected a mapping"),
    ],
)
def test_bad_config(data, match):
    with pytest.raises(ConfigError, match=match):
        EstimatorConfig.from_dict(data)


def test_override_errors():
    with pytest.raises(ConfigError, match="key=value"):
        GapConfig().with_overrides(["sor_k"])
    with pytest.raises(ConfigError, match="did you mean 'sor_k'"):
        GapConfig().with_overrides(["sork=3"])


def test_config_file_errors(tmp_path):
    with pytest.raises(InputError, match="not found"):
        load_config(tmp_path / "none.yaml")
    p = tmp_path / "bad.yaml"
    p.write_text("gaps: [1, 2\n")
    with pytest.raises(InputError, match="bad.yaml: not valid YAML"):
        load_config(p)
    p.write_text("gaps:\n  sorr_k: 3\n")
    with pytest.raises(ConfigError, match=r"bad.yaml.gaps: unknown key 'sorr_k'"):
        load_config(p)


@settings(max_examples=300, deadline=None)
@given(st.text(max_size=200))
def test_fuzz_yaml_config_only_input_errors(tmp_path_factory, text):
    p = tmp_path_factory.getbasetemp() / "fuzz.yaml"
    p.write_text(text, encoding="utf-8")
    try:
        load_config(p)
    except InputError:
        pass


@settings(max_examples=300, deadline=None)
@given(st.recursive(st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=8),
                    lambda c: st.lists(c, max_size=3) | st.dictionaries(st.sampled_from(
                        ["gaps", "screws", "sor_k", "threshold", "roi", "dp", "x", "enabled"]), c, max_size=4),
                    max_leaves=12))
def test_fuzz_config_dicts_only_config_errors(data):
    try:
        EstimatorConfig.from_dict(data if isinstance(data, dict) else {"gaps": data})
    except ConfigError:
        pass
