# @package _global_
# optuna_1d at scale=paper: nothing changed -- every key not searched keeps the case's paper setting
# (conf/case/sh1d_*.yaml, the paper's Table hp_settings). For a GPU: add trainer.accelerator=gpu if auto misses it.
{}
