# data -> (later: hha -> experiments -> report). `dvc repro` reruns only what changed.
# Stages read Hydra's conf/ files as dependencies, because `dvc repro` does not recompose
# Hydra configs into params.yaml.
stages:
  data:
    cmd: python -m trip_exp.data synth --profile ${profile} --seed ${seed} --out data/twin --force --jobs 2
    deps:
      - trip_exp/data/synthetic.py
      - conf/profile/${profile}.yaml
    params:
      - profile
      - seed
    outs:
      - data/twin
