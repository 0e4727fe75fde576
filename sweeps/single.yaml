# @package _global_
# One job with the approach's default hyperparameters, as a multirun (so a DVC stage can run
# either this or a grid): `python -m trip_exp +sweep=single modality=hha`.
hydra:
  mode: MULTIRUN
  sweeper:
    params: {}
