"""Every scene's config composes and validates; bad values stop with one clear line before any work."""
import re
import subprocess
import sys
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from avalanche_pinn.config import ConfigError, validate
from conftest import CONF, ROOT, compose

CASES_1D = ["sh1d_coupled", "sh1d_decoupled_h", "sh1d_decoupled_u"]
PAPER_1D = {  # Table hp_settings: width, epochs, N_col, N_ic, N_bc
    "sh1d_decoupled_h": (8, 5000, 2000, 1000, 1000),
    "sh1d_decoupled_u": (32, 10000, 10000, 2000, 0),
    "sh1d_coupled": (64, 20000, 20000, 3000, 3000),
}


@pytest.mark.parametrize("case", CASES_1D)
def test_1d_scene_composes_with_the_papers_settings(case):
    cfg = compose([f"case={case}"])
    validate(cfg)
    width, epochs, n_col, n_ic, n_bc = PAPER_1D[case]
    assert (cfg.model.width, cfg.model.depth, cfg.trainer.epochs) == (width, 5, epochs)
    assert (cfg.data.n_collocation, cfg.data.n_ic, cfg.data.n_bc) == (n_col, n_ic, n_bc)
    assert cfg.optim.lr == 1e-3 and cfg.optim.scheduler == "none"
    assert (cfg.case.x_min, cfg.case.x_max, cfg.case.t_max) == (-8.0, 10.0, 4.0)
    assert cfg.case.friction_direction == "downslope"
    assert cfg.loss.w_pde == cfg.loss.w_ic == cfg.loss.w_bc == 1.0


def test_command_line_overrides_win_over_case_defaults():
    cfg = compose(["case=sh1d_decoupled_h", "model.width=32", "seed=3", "trainer.max_time=00:00:02:00"])
    assert cfg.model.width == 32 and cfg.seed == 3 and cfg.trainer.max_time == "00:00:02:00"


def test_every_case_file_composes():
    for path in sorted((CONF / "case").glob("*.yaml")):
        cfg = compose([f"case={path.stem}"])
        assert cfg.case.name == path.stem


@pytest.mark.parametrize(
    "override, message",
    [
        ("model.width=0", "model.width=0 must be a positive integer"),
        ("model.depth=-1", "model.depth"),
        ("trainer.epochs=0", "trainer.epochs=0 must be >= 1"),
        ("case.zeta_deg=95", "case.zeta_deg=95"),
        ("case.delta_deg=0", "case.delta_deg=0"),
        ("case.x_min=20", "case.x_min=20"),
        ("optim.lr=-1", "optim.lr"),
        ("data.resample_every=-5", "data.resample_every"),
        ("physics.derivatives=magic", "physics.derivatives"),
        ("physics.friction_law=viscous", "physics.friction_law"),
        ("trainer.max_time=soon", "trainer.max_time"),
        ("+model.colour=red", "unknown key(s) in model"),
        ("loss.volume_within_reach=sometimes", "loss.volume_within_reach='sometimes' must be true or false"),
        ("model.output_init=ones", "model.output_init='ones': expected xavier|zero"),
        ("optim.lr=inf", "optim.lr=inf must be a finite number"),
        ("loss.w_pde=nan", "loss.w_pde=nan must be a finite number"),
        ("model.hard_ic_time=abc", "model.hard_ic_time='abc' must be a finite number"),
        ("optim.plateau_factor=abc", "optim.plateau_factor='abc' must be a finite number"),
        ("trainer.keep_freed_memory=sometimes", "trainer.keep_freed_memory='sometimes' must be true or false"),
    ],
)
def test_bad_values_raise_a_config_error(override, message):
    cfg = compose([override])
    with pytest.raises(ConfigError, match=re.escape(message)):
        validate(cfg)


def run_train(args, tmp_path):
    return subprocess.run([sys.executable, str(ROOT / "train.py"), f"hydra.run.dir={tmp_path}", *args],
                          capture_output=True, text=True, cwd=ROOT, timeout=120)


def test_bad_config_exits_nonzero_with_one_line_and_no_success(tmp_path):
    out = run_train(["model.width=0"], tmp_path / "run")
    assert out.returncode == 2
    assert out.stderr.strip().splitlines()[-1] == "error: model.width=0 must be a positive integer"
    assert not (tmp_path / "run" / "metrics.json").exists()
    assert not (tmp_path / "run" / "checkpoints").exists()


def test_unknown_case_lists_the_known_ones(tmp_path):
    out = run_train(["case=c9"], tmp_path / "run")
    assert out.returncode != 0
    assert "Could not find 'case/c9'" in out.stderr and "sh1d_coupled" in out.stderr
    assert "Traceback" not in out.stderr


def test_override_typo_gets_hydras_message(tmp_path):
    out = run_train(["modle.width=3"], tmp_path / "run")
    assert out.returncode != 0
    assert "modle" in out.stderr and "Traceback" not in out.stderr


@pytest.mark.parametrize("preset", ["trainer=paper", "trainer=cpu2d", "trainer=ddp", "experiment=c4_cpu",
                                    "experiment=sh1d_fast", "reference=titan2d_like"])
def test_presets_compose_and_validate(preset):
    cfg = compose(["case=c4", preset] if preset.startswith(("trainer", "reference")) else [preset])
    validate(cfg)
    if preset == "trainer=ddp":
        assert cfg.trainer.strategy == "ddp" and cfg.trainer.accelerator == "gpu"
    if preset == "trainer=paper":
        assert (cfg.trainer.epochs, cfg.trainer.lbfgs_steps) == (500000, 1000)


@pytest.mark.parametrize("case", ["c1", "c2", "c3", "c4", "pseudo2d_15", "pseudo2d_20", "pseudo2d_30"])
def test_data_free_preset_composes_on_every_2d_scene_without_data_or_reference_envelope(case):
    cfg = compose(["experiment=data_free", f"case={case}"])
    validate(cfg)
    assert cfg.case.name == case and cfg.loss.w_data == 0.0
    assert cfg.data.collocation_region == "kinematic" and cfg.model.hard_ic
    assert cfg.data.time_distribution == "log"


def _changed_keys(base, cfg) -> set[str]:
    """The model/data/loss/optim keys whose values differ between two composed configs."""
    flat = lambda c: {f"{g}.{k}": v for g in ("model", "data", "loss", "optim") for k, v in c[g].items()}
    return {k for k, v in flat(cfg).items() if flat(base)[k] != v}


@pytest.mark.parametrize("ablation", sorted(p.stem for p in (CONF / "ablation").glob("*.yaml")))
def test_every_ablation_composes_on_the_data_free_preset_and_changes_one_thing(ablation):
    base = compose(["experiment=data_free"])
    cfg = compose(["experiment=data_free", f"+ablation={ablation}"])
    validate(cfg)
    assert cfg.ablation_name == ablation
    changed = _changed_keys(base, cfg)
    assert len(changed) == (0 if ablation == "full" else 1), changed


LAGRANGIAN_ABLATIONS = sorted(f"lagrangian/{p.stem}" for p in (CONF / "ablation" / "lagrangian").glob("*.yaml"))


@pytest.mark.parametrize("ablation", ["full", "no_time_warp", "no_ema", "xavier_init", "uniform_time"]
                         + LAGRANGIAN_ABLATIONS)
def test_the_lagrangian_ablations_compose_on_its_preset_and_change_one_thing(ablation):
    base = compose(["experiment=lagrangian"])
    cfg = compose(["experiment=lagrangian", f"+ablation={ablation}"])
    validate(cfg)
    assert cfg.ablation_name == ablation.split("/")[-1]
    changed = _changed_keys(base, cfg)
    assert len(changed) == (0 if ablation == "full" else 1), changed
    assert cfg.model.frame == "lagrangian"


@pytest.mark.parametrize("group, frame, cls", [("eulerian", "eulerian", "EulerianFormulation"),
                                               ("flow_map", "lagrangian", "FlowMapFormulation")])
def test_the_model_group_chooses_the_formulation_class(group, frame, cls):
    from avalanche_pinn.models.formulations import build_formulation
    from avalanche_pinn.scenes import build_scene

    overrides = ["case=c4", f"model={group}"] + (["data.collocation_region=labels", "model.hard_ic_edge_width=0.005"]
                                                  if group == "flow_map" else [])
    cfg = compose(overrides)
    validate(cfg)
    assert cfg.model.frame == frame and cfg.model._target_.endswith("." + cls)
    formulation = build_formulation(build_scene(cfg.case), cfg.model, cfg.physics, cfg.loss)
    assert type(formulation).__name__ == cls and formulation.frame == frame


def test_a_frame_that_contradicts_the_formulation_class_is_refused_in_one_line():
    with pytest.raises(ConfigError, match="model=eulerian\\|flow_map"):
        validate(compose(["case=c4", "model.frame=lagrangian", "data.collocation_region=labels",
                          "model.hard_ic_edge_width=0.005"]))


@pytest.mark.parametrize("case", ["c1", "c2", "c3", "c4"])
def test_2d_scenes_compose_with_the_papers_settings(case):
    cfg = compose([f"case={case}"])
    validate(cfg)
    assert (cfg.model.width, cfg.model.depth, cfg.model.h_transform) == (64, 5, "softplus")
    assert (cfg.data.n_collocation, cfg.data.n_ic, cfg.data.n_bc, cfg.data.resample_every) == (50000, 5000, 4000, 500)
    assert cfg.data.time_distribution == "beta" and (cfg.data.beta_a, cfg.data.beta_b) == (1.0, 3.0)
    assert (cfg.loss.w_pde, cfg.loss.w_ic, cfg.loss.w_bc, cfg.loss.w_data) == (1.0, 1.0, 1.0, 50.0)
    assert cfg.optim.scheduler == "plateau" and cfg.optim.plateau_patience == 5000
    assert len(cfg.case.observation_points_m) == 10


def test_2d_bad_values_are_config_errors():
    with pytest.raises(ConfigError, match="H0_m"):
        validate(compose(["case=c4", "case.H0_m=-1"]))
    with pytest.raises(ConfigError, match="reference.cfl"):
        validate(compose(["case=c4", "reference.cfl=1.5"]))


@pytest.mark.parametrize("case", ["pseudo2d_15", "pseudo2d_20", "pseudo2d_30"])
def test_data_free_strip_preset_is_the_data_free_one_with_half_uniform_times_8000_points_and_xavier_start(case):
    strip = compose(["experiment=data_free_strip", f"case={case}"])
    free = compose(["experiment=data_free", f"case={case}", "data.time_distribution=log_mixed",
                    "data.n_collocation=8000", "model.output_init=xavier", "loss.volume_within_reach=false"])
    validate(strip)
    assert OmegaConf.to_container(strip, resolve=True) == OmegaConf.to_container(free, resolve=True)
    assert compose(["experiment=data_free_strip"]).case.name == "pseudo2d_15"


def test_keep_freed_memory_sets_glibcs_thresholds_where_there_is_glibc():
    import platform

    from avalanche_pinn.allocator import keep_freed_memory

    glibc = sys.platform.startswith("linux") and platform.libc_ver()[0] == "glibc"
    assert keep_freed_memory() is glibc


@pytest.mark.parametrize("group", ["model", "data", "loss", "optim", "trainer", "physics"])
def test_group_files_state_only_known_keys_that_differ_from_the_schema(group):
    """The dataclass is the one source of a group's defaults: a file of the group composes it (`defaults: [schema,
    _self_]` or another file of the group) and states only keys of the schema whose value differs."""
    import yaml

    from avalanche_pinn.config import GROUP_SCHEMAS, schema_defaults

    defaults = schema_defaults(GROUP_SCHEMAS[group])
    files = sorted((Path(__file__).resolve().parents[1] / "conf" / group).glob("*.yaml"))
    assert files
    for path in files:
        node = yaml.safe_load(path.read_text()) or {}
        chain = node.pop("defaults", [])
        assert chain and chain[-1] == "_self_" and (chain[0] == "schema" or (path.parent / f"{chain[0]}.yaml").exists())
        for key, value in node.items():
            assert key in defaults, f"{path.name}: {key} is not a {group} key"
            assert value != defaults[key], f"{path.name}: {key}={value!r} is the schema's default already"


def test_composed_groups_hold_exactly_the_schema_keys():
    from avalanche_pinn.config import GROUP_SCHEMAS, schema_defaults

    for experiment in ("sh1d_fast", "lagrangian_data", "data_free"):
        cfg = compose([f"experiment={experiment}"])
        for group, schema in GROUP_SCHEMAS.items():
            assert set(cfg[group]) == set(schema_defaults(schema)), (experiment, group)
