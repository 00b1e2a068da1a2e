"""Fuzzing the numeric config keys of train.py and reference.py (finite, infinite, NaN, negative, zero, strings):
every draw is either accepted by the checks that run before any work, or refused with one line naming the key.

Most draws call those checks directly (what train.py / reference.py run before anything is written); a handful run
the entry points' command lines (their cli(), in this process; test_robustness runs the real interpreter) and check
exit status 2, one line on stderr, no traceback, no run folder."""
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from avalanche_pinn.config import ConfigError, validate
from avalanche_pinn.validation import check_config_values
from conftest import compose, run_cli

TRAIN_KEYS = ["model.width", "model.depth", "model.hard_ic_time", "optim.lr", "optim.plateau_factor",
              "optim.lbfgs_lr", "loss.w_pde", "loss.w_ic", "loss.w_bc", "loss.w_data", "data.n_collocation",
              "data.n_ic", "trainer.epochs", "trainer.lbfgs_steps", "physics.sign_smoothing", "case.t_max",
              "case.eps", "case.zeta_deg", "case.delta_deg", "case.x_min", "seed", "evaluation.nx"]
REFERENCE_KEYS = ["reference.dx", "reference.cfl", "reference.h_dry", "reference.n_snapshots", "reference.diag_dt",
                  "case.g_m_s2", "case.rho_kg_m3", "case.H0_m", "case.R0_m", "case.t_max", "case.zeta_deg",
                  "case.delta_deg", "case.phi_deg", "case.x_max"]

VALUES = st.one_of(
    st.sampled_from(["inf", "-inf", "nan", "abc", "1e3x", "''", "0", "-1", "-0.5", "1e308", "2e32", "true"]),
    st.integers(min_value=-10**12, max_value=10**12).map(str),
    st.floats(allow_nan=False, allow_infinity=False, width=32).map(repr),
)
BAD_VALUES = st.sampled_from(["inf", "-inf", "nan", "abc", "-1"])


def _train_checks(cfg) -> None:
    """What train.py runs before writing anything: the config values, the config, the scene."""
    from avalanche_pinn.scenes import build_scene

    check_config_values(cfg)
    validate(cfg)
    try:
        build_scene(cfg.case)
    except ValueError as err:
        raise ConfigError(str(err)) from None


def _reference_checks(cfg) -> None:
    """What reference.py runs before any work (its `run` up to the solve)."""
    from avalanche_pinn.reference import ReferenceSettings
    from avalanche_pinn.reference.solver2d import Grid2D, snapshot_times
    from avalanche_pinn.scenes import build_scene

    check_config_values(cfg, reference_only=True)
    settings = ReferenceSettings.from_config(cfg.reference)
    scene = build_scene(cfg.case)
    if scene.dimension == 2:
        Grid2D.for_scene(scene, settings.dx, n_snapshots=len(snapshot_times(scene, settings)))


_BASE = {}


def _config(config_name: str, case: str, key: str, value: str):
    """The composed config with key=value, as Hydra parses the override's value (composed once per case: a draw
    only sets one key on a copy)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from omegaconf import OmegaConf

    if (config_name, case) not in _BASE:
        _BASE[config_name, case] = compose([f"case={case}"], config_name=config_name)
    cfg = OmegaConf.create(OmegaConf.to_container(_BASE[config_name, case], resolve=True))
    parsed = OverridesParser.create().parse_override(f"{key}={value}").value()
    OmegaConf.update(cfg, key, parsed, merge=False)
    return cfg


def _accepted_or_names_key(check, config_name, case, key, value) -> None:
    cfg = _config(config_name, case, key, value)
    try:
        check(cfg)
    except ValueError as err:  # ConfigError is one
        message = str(err)
        assert "\n" not in message.strip(), message
        leaf = key.split(".")[-1]
        assert leaf in message, f"{key}={value}: {message}"


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(key=st.sampled_from(TRAIN_KEYS), value=VALUES)
def test_train_config_values(key, value):
    _accepted_or_names_key(_train_checks, "config", "sh1d_coupled", key, value)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(key=st.sampled_from(REFERENCE_KEYS), value=VALUES)
def test_reference_config_values(key, value):
    _accepted_or_names_key(_reference_checks, "reference", "c4", key, value)


@pytest.mark.parametrize("script, case, keys", [("train.py", "sh1d_coupled", TRAIN_KEYS),
                                                ("reference.py", "c4", REFERENCE_KEYS)])
@settings(max_examples=3, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_entry_points_refuse_bad_values_with_one_line(tmp_path_factory, script, case, keys, data):
    key = data.draw(st.sampled_from([k for k in keys if k not in ("case.x_min", "case.x_max")]), label="key")
    value = data.draw(BAD_VALUES, label="value")
    if value == "-1" and key in ("case.x_min", "case.x_max"):
        return
    run_dir = tmp_path_factory.mktemp("fuzz") / "run"
    out = run_cli(script, [f"case={case}", f"{key}={value}", f"hydra.run.dir={run_dir}"])
    assert out.returncode == 2, (key, value, out.stderr[-2000:])
    assert "Traceback" not in out.stderr
    last = out.stderr.strip().splitlines()[-1]
    assert last.startswith("error: ") and key.split(".")[-1] in last, (key, value, last)
    assert not run_dir.exists()
