# Where runs and sweeps write. Single runs: outputs/<case>/<timestamp>; sweeps: multirun/<date>/<time>/<job>.
run:
  dir: outputs/${case.name}/${now:%Y-%m-%d_%H-%M-%S}
sweep:
  dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
  subdir: ${hydra.job.num}
job:
  chdir: false
