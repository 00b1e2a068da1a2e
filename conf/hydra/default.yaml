# Where runs and sweeps write. Single runs: outputs/<case>/<timestamp>; sweeps: multirun/<date>/<time>/<job>, or the
# top-level key sweep_dir where an experiment preset sets one (this file is merged after the preset, so a preset's own
# hydra.sweep.dir would be overwritten).
run:
  dir: outputs/${case.name}/${now:%Y-%m-%d_%H-%M-%S}
sweep:
  dir: ${oc.select:sweep_dir,'multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}'}
  subdir: ${hydra.job.num}
job:
  chdir: false
# When a multirun ends (or aborts), collect every job's metrics.json + overrides into <sweep dir>/summary.csv and
# draw the study figures (<sweep dir>/figures/). Same as `python -m avalanche_pinn.report <sweep dir>` afterwards.
callbacks:
  aggregate_sweep:
    _target_: avalanche_pinn.report.AggregateSweep
    figures: true
    jobs: [train]          # sweeps of train.py only (reference.py shares this file but writes no metrics.json)
