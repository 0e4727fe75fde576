# data -> hha -> pretrain (rgb, hha, d) -> experiments (Table I's approaches, Table II) -> report.
# `dvc repro` reruns only what changed. Every experiment stage runs one Hydra multirun whose
# runs land in the MLflow experiment dvc-<profile>; its output is a receipt naming those runs
# (results/runs/*.json), which is what the report reads. Ctrl-C (or SIGTERM to dvc) stops the
# running stage's jobs; their runs end KILLED and the stage writes no receipt. Finished runs with the same config
# hash are reused (resume), so a rerun stage only trains what is new. Each stage depends on
# the code that can change its output, and no more (tests/test_pipeline.py checks the lists).
vars:
  - data: data/twin
    hha: data/hha
stages:
  data:
    cmd: python -m trip_exp.data synth --profile ${profile} --seed ${data_seed} --out ${data} --force --jobs ${jobs} --no-hha
    deps:
      - requirements.lock  # the same code on other library versions is another program
      - trip_exp/data/twin
    params:
      - profile
      - data_seed
      - conf/profile/${profile}.yaml:  # the twin it renders, not the rest of the profile
          - profile.twin
    outs:
      - ${data}:
          cache: false  # committed: see docs/reproducibility.md
  hha:
    cmd: python -m trip_exp.data hha ${data} --out ${hha} --floor-limit ${floor_limit_m} --jobs ${jobs}
    deps:
      - ${data}
      - requirements.lock
      - trip_exp/data/hha.py
    params:
      - floor_limit_m
    outs:
      - ${hha}:
          cache: false
  pretrain:
    cmd: >-
      python -m trip_exp.pretrain -m modality=rgb,hha,d profile=${profile} out_dir=data/pretrained
      tracking.experiment=dvc-pretrain-${profile} ${launch}
    deps:
      - requirements.lock
      - trip_exp/pretrain.py
      - trip_exp/schema.py
      - trip_exp/callbacks.py
      - trip_exp/data
      - trip_exp/models
      - trip_exp/train.py
      - conf/pretrain.yaml
      - conf/model/fcn32s_vgg16.yaml
    params:
      - profile
      - conf/profile/${profile}.yaml:  # what the pretraining reads, not the fine-tuning settings
          - profile
          - model.width
          - data
    outs:
      - data/pretrained:
          cache: false
  table1:
    # One stage per fusion; its modalities run as one multirun, side by side on the launcher.
    foreach: ${table1}
    do:
      cmd: >-
        python -m trip_exp +sweep=grid_${key} modality=${item.modality}
        profile=${profile} seed=${seed} grid=${grid} data.root=${data} data.hha_root=${hha}
        model.init=weights model.weights.rgb=${weights.rgb} model.weights.hha=${weights.hha} model.weights.d=${weights.d}
        tracking.experiment=dvc-${profile} receipt=results/runs/${key}.json ${launch}
      deps: &experiment_deps
        - ${data}
        - ${hha}
        - data/pretrained
        - requirements.lock
        - trip_exp/__main__.py
        - trip_exp/config.py
        - trip_exp/schema.py
        - trip_exp/callbacks.py
        - trip_exp/experiment.py
        - trip_exp/train.py
        - trip_exp/stacked.py
        - trip_exp/fold_runs.py
        - trip_exp/metrics.py
        - trip_exp/tracking.py
        - trip_exp/store.py
        - trip_exp/provenance.py
        - trip_exp/sqlite_reader.py
        - trip_exp/liveness.py
        - trip_exp/data/__init__.py
        - trip_exp/data/layout.py
        - trip_exp/data/folds.py
        - trip_exp/data/dataset.py
        - trip_exp/models
        - conf
        - sweeps
      params:
        - profile
        - seed
        - grid
        - weights
        - table1.${key}
      outs:
        - results/runs/${key}.json:
            cache: false
  late_overlay:
    # Combines the single-modality nets of the `none` stage (colour and each modality).
    cmd: >-
      python -m trip_exp +sweep=grid_late_overlay modality=${late_overlay.modality}
      profile=${profile} seed=${seed} grid=${grid} data.root=${data} data.hha_root=${hha}
      model.init=weights model.weights.rgb=${weights.rgb} model.weights.hha=${weights.hha} model.weights.d=${weights.d}
      tracking.experiment=dvc-${profile} receipt=results/runs/late_overlay.json ${launch}
    deps:
      - ${data}
      - ${hha}
      - data/pretrained
      - requirements.lock
      - trip_exp/__main__.py
      - trip_exp/config.py
      - trip_exp/schema.py
      - trip_exp/callbacks.py
      - trip_exp/experiment.py
      - trip_exp/train.py
      - trip_exp/stacked.py
      - trip_exp/fold_runs.py
      - trip_exp/metrics.py
      - trip_exp/tracking.py
      - trip_exp/store.py
      - trip_exp/provenance.py
      - trip_exp/sqlite_reader.py
      - trip_exp/liveness.py
      - trip_exp/data/__init__.py
      - trip_exp/data/layout.py
      - trip_exp/data/folds.py
      - trip_exp/data/dataset.py
      - trip_exp/models
      - conf
      - sweeps
      - results/runs/none.json
    params:
      - profile
      - seed
      - grid
      - weights
      - late_overlay
    outs:
      - results/runs/late_overlay.json:
          cache: false
  table2:
    cmd: >-
      python -m trip_exp +sweep=${table2.sweep}
      profile=${profile} seed=${seed} data.root=${data} data.hha_root=${hha}
      model.init=weights model.weights.rgb=${weights.rgb} model.weights.hha=${weights.hha} model.weights.d=${weights.d}
      tracking.experiment=dvc-${profile} receipt=results/runs/table2.json ${launch}
    deps: *experiment_deps
    params:
      - profile
      - seed
      - weights
      - table2
    outs:
      - results/runs/table2.json:
          cache: false
  report:
    cmd: python -m trip_exp.report --experiment dvc-${profile} --receipts results/runs --out results
    deps:
      - requirements.lock
      - trip_exp/report.py
      - trip_exp/environment.py
      - trip_exp/tables.py
      - trip_exp/evidence.py
      - trip_exp/metrics.py
      - trip_exp/plots.py
      - trip_exp/paper_tables.csv
      - trip_exp/claims.yaml
      - results/runs/none.json
      - results/runs/early.json
      - results/runs/mid.json
      - results/runs/late_prop.json
      - results/runs/late_overlay.json
      - results/runs/table2.json
    outs:
      - results/table1.md:
          cache: false
      - results/table1.tex:
          cache: false
      - results/table1.csv:
          cache: false
      - results/table2.md:
          cache: false
      - results/table2.tex:
          cache: false
      - results/table2.csv:
          cache: false
      - results/claims.md:
          cache: false
      - results/claims.csv:
          cache: false
      - results/environment.json:
          cache: false
      - results/fig_pr_nonfusion.png:
          cache: false
      - results/fig_pr_nonfusion.pdf:
          cache: false
      - results/fig_pr_fusion.png:
          cache: false
      - results/fig_pr_fusion.pdf:
          cache: false
      - results/fig_iou_objdet.png:
          cache: false
      - results/fig_iou_objdet.pdf:
          cache: false
      - results/fig_claims.png:
          cache: false
      - results/fig_claims.pdf:
          cache: false
      - results/fig_seeds.png:
          cache: false
      - results/fig_seeds.pdf:
          cache: false
    metrics:
      - results/metrics.json:
          cache: false
    plots:
      - results/curves:
          cache: false
          x: recall
          y: precision
          template: linear
