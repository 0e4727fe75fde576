# data -> hha -> pretrain (TripNet's, rgb, hha, d) -> experiments (Table I, Table II) -> report.
# `dvc repro` reruns only what changed. Every experiment stage runs one Hydra multirun whose
# runs land in the MLflow experiment dvc-<profile>; its output is a receipt naming those runs
# (results/runs/*.json), which is what the report reads. Ctrl-C (or SIGTERM to dvc) stops the
# running stage's jobs; their runs end KILLED and the stage writes no receipt. Finished runs
# with the same resume key are reused, so a rerun stage only trains what is new. Each stage
# depends on the code that can change its output and no more: for the pretrain and
# experiment stages that is `trip_exp/result_code.py`'s definition (shared folders plus each
# approach's own module, config and sweep), which the resume keys use too; the plumbing
# (tracking/, app/, tools/) is not a dependency. tests/test_pipeline.py checks the lists.
vars:
  - data: data/twin
    hha: data/hha
stages:
  data:
    cmd: python -m trip_exp.data synth --profile ${profile} --seed ${data_seed} --out ${data} --force --jobs ${jobs} --no-hha
    deps:
      - requirements.lock  # the same code on other library versions is another program
      - trip_exp/data/__main__.py  # the command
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
      - trip_exp/data/__main__.py  # the command
      - trip_exp/data/layout.py  # reads the depth frames
      - trip_exp/data/hha.py
    params:
      - floor_limit_m
    outs:
      - ${hha}:
          cache: false
  pretrain:
    # Every pretrained net in one multirun on the launcher: TripNet's AlexNet (the stand-in for
    # the ImageNet net its prototype started from) first, its job the longest, the colour, HHA
    # and depth FCN-32s beside it. One stage, so no core waits between them; the experiment
    # stages read the nets' files, so a change to one net's code reruns this stage but only the
    # stages whose net's bytes changed. It runs on the CPU at `pretrain_kernels`, not
    # `kernels`: the nets are the experiments' inputs, the same bytes on any AVX2 machine.
    cmd: >-
      TRIP_EXP_KERNELS=${pretrain_kernels} python -m trip_exp.pretraining -m net=tripnet,rgb,hha,d profile=${profile}
      out_dir=data/pretrained tracking.experiment=dvc-pretrain-${profile} ${launch} train.device=cpu
    deps:
      - requirements.lock
      - trip_exp/kernels.py
      - trip_exp/config
      - trip_exp/data
      - trip_exp/models
      - trip_exp/training
      - trip_exp/pretraining
      - trip_exp/approaches/__init__.py
      - trip_exp/approaches/tripnet.py
      - conf/pretrain.yaml
      - conf/net
      - conf/fusion/none.yaml
      - conf/modality
      - conf/model/fcn32s_vgg16.yaml
      - conf/model/tripnet.yaml
      - conf/optimiser/adam.yaml
    params:
      - profile
      - pretrain_kernels  # the SIMD level its kernels run at (trip_exp/kernels.py), not `kernels`
      - launch  # its thread count changes the bits of the nets it trains
      - conf/profile/${profile}.yaml:  # what the pretraining reads, not the fine-tuning settings
          - profile
          - model.width
          - data
    outs:
      - data/pretrained/rgb.pt:
          cache: false
      - data/pretrained/rgb.json:
          cache: false
      - data/pretrained/hha.pt:
          cache: false
      - data/pretrained/hha.json:
          cache: false
      - data/pretrained/d.pt:
          cache: false
      - data/pretrained/d.json:
          cache: false
      - data/pretrained/tripnet-rgb.pt:
          cache: false
      - data/pretrained/tripnet-rgb.json:
          cache: false
  table1:
    # One stage per fusion that trains (its grid: sweeps/grid_<fusion>.yaml; `grid` says how
    # much of it runs); its modalities and seeds run as one multirun, side by side.
    foreach: ${table1}
    do:
      cmd: >-
        TRIP_EXP_KERNELS=${kernels} python -m trip_exp +sweep=grid_${key} modality=${item.modality} seed=${seeds}
        profile=${profile} grid=${grid} data.root=${data} data.hha_root=${hha}
        model.init=weights model.weights.rgb=${weights.rgb} model.weights.hha=${weights.hha} model.weights.d=${weights.d}
        tracking.experiment=dvc-${profile} receipt=results/runs/${key}.json ${launch}
      deps:
        - ${data}
        - ${hha}
        - data/pretrained/rgb.pt  # the nets, not their records (run ids, seconds)
        - data/pretrained/hha.pt
        - data/pretrained/d.pt
        - requirements.lock  # the same code on other library versions is another program
        - trip_exp/kernels.py
        - trip_exp/config
        - trip_exp/data/__init__.py
        - trip_exp/data/layout.py
        - trip_exp/data/folds.py
        - trip_exp/data/dataset.py
        - trip_exp/models
        - trip_exp/training
        - trip_exp/scoring
        - trip_exp/pipeline
        - trip_exp/approaches/__init__.py
        - trip_exp/approaches/${key}.py
        - conf/config.yaml  # what composes a run: not conf/tracking or conf/hydra (plumbing)
        - conf/modality
        - conf/model
        - conf/data
        - conf/folds
        - conf/optimiser
        - conf/profile
        - conf/fusion/${key}.yaml
        - sweeps/grid_${key}.yaml
      params:
        - profile
        - kernels  # the SIMD level of every library's kernels (trip_exp/kernels.py)
        - seeds
        - grid
        - weights
        - launch  # its thread count changes the bits of the nets it trains
        - table1.${key}
      outs:
        - results/runs/${key}.json:
            cache: false
  combine:
    # One stage per approach that combines other approaches' nets instead of training
    # (params.yaml's `combine`: its modalities and the approach whose runs it reads).
    foreach: ${combine}
    do:
      cmd: >-
        TRIP_EXP_KERNELS=${kernels} python -m trip_exp +sweep=grid_${key} modality=${item.modality} seed=${seeds}
        profile=${profile} grid=${grid} data.root=${data} data.hha_root=${hha}
        model.init=weights model.weights.rgb=${weights.rgb} model.weights.hha=${weights.hha} model.weights.d=${weights.d}
        tracking.experiment=dvc-${profile} receipt=results/runs/${key}.json ${launch}
      deps:
        - ${data}
        - ${hha}
        - data/pretrained/rgb.pt  # the nets, not their records (run ids, seconds)
        - data/pretrained/hha.pt
        - data/pretrained/d.pt
        - requirements.lock  # the same code on other library versions is another program
        - trip_exp/kernels.py
        - trip_exp/config
        - trip_exp/data/__init__.py
        - trip_exp/data/layout.py
        - trip_exp/data/folds.py
        - trip_exp/data/dataset.py
        - trip_exp/models
        - trip_exp/training
        - trip_exp/scoring
        - trip_exp/pipeline
        - trip_exp/approaches/__init__.py
        - trip_exp/approaches/${key}.py
        - trip_exp/approaches/${item.sources}.py  # the nets it combines
        - conf/config.yaml  # what composes a run: not conf/tracking or conf/hydra (plumbing)
        - conf/modality
        - conf/model
        - conf/data
        - conf/folds
        - conf/optimiser
        - conf/profile
        - conf/fusion/${key}.yaml
        - conf/fusion/${item.sources}.yaml
        - sweeps/grid_${key}.yaml
        - sweeps/grid_${item.sources}.yaml
        - results/runs/${item.sources}.json
      params:
        - profile
        - kernels  # the SIMD level of every library's kernels (trip_exp/kernels.py)
        - seeds
        - grid
        - weights
        - launch  # its thread count changes the bits of the nets it trains
        - combine.${key}
      outs:
        - results/runs/${key}.json:
            cache: false
  table2:
    # Table II (sweeps/table2.yaml's split): TripNet from its own net, then the colour and HHA
    # FCNs; TripNet's seeds first, so the FCNs' short jobs fill the other core beside them.
    cmd: >-
      TRIP_EXP_KERNELS=${kernels} python -m trip_exp -m +approach=${table2.approaches} folds=${table2.folds} seed=${seeds}
      profile=${profile} data.root=${data} data.hha_root=${hha}
      model.init=weights model.weights.rgb=${weights.rgb} model.weights.hha=${weights.hha} model.weights.d=${weights.d}
      model.weights.tripnet=${weights.tripnet}
      tracking.experiment=dvc-${profile} receipt=results/runs/table2.json ${launch}
    deps:
      - ${data}
      - ${hha}
      - data/pretrained/rgb.pt  # the nets, not their records (run ids, seconds)
      - data/pretrained/hha.pt
      - data/pretrained/d.pt
      - ${weights.tripnet}
      - requirements.lock  # the same code on other library versions is another program
      - trip_exp/kernels.py
      - trip_exp/config
      - trip_exp/data/__init__.py
      - trip_exp/data/layout.py
      - trip_exp/data/folds.py
      - trip_exp/data/dataset.py
      - trip_exp/models
      - trip_exp/training
      - trip_exp/scoring
      - trip_exp/pipeline
      - trip_exp/approaches/__init__.py
      - trip_exp/approaches/none.py
      - trip_exp/approaches/tripnet.py
      - conf/config.yaml  # what composes a run: not conf/tracking or conf/hydra (plumbing)
      - conf/modality
      - conf/model
      - conf/data
      - conf/folds
      - conf/optimiser
      - conf/profile
      - conf/fusion/none.yaml
      - conf/approach/none_hha.yaml
      - conf/approach/none_rgb.yaml
      - conf/approach/tripnet.yaml
    params:
      - profile
      - kernels  # the SIMD level of every library's kernels (trip_exp/kernels.py)
      - seeds
      - weights
      - launch  # its thread count changes the bits of the nets it trains
      - table2
    outs:
      - results/runs/table2.json:
          cache: false
  report:
    cmd: TRIP_EXP_KERNELS=${kernels} python -m trip_exp.report --experiment dvc-${profile} --receipts results/runs --out results
    params:
      - kernels  # the bootstrap's sums
    deps:
      - requirements.lock
      - trip_exp/kernels.py
      - trip_exp/report  # tables, evidence, figures, the paper's values and claims
      - trip_exp/scoring  # the metrics
      - trip_exp/tracking/plots.py  # the curve figures
      - trip_exp/tracking/runs.py  # the names of the metrics it reads
      - trip_exp/approaches  # the rows' labels
      - trip_exp/config  # composes the fusions' defaults (row identity) and the paper profile
      - conf/config.yaml  # ... from these: report.html's protocol section, the rows' settings;
      - conf/approach  # not conf/tracking or conf/hydra (where and how runs are made, --help)
      - conf/data
      - conf/folds
      - conf/fusion
      - conf/modality
      - conf/model
      - conf/optimiser
      - conf/profile
      - sweeps  # which fusion settings are grid points, not rows
      - trip_exp/tracking/provenance.py  # the params it compares
      - trip_exp/tracking/environment.py  # environment.json
      - results/runs  # every experiment stage's receipt: a new approach's stage joins by itself
      - docs/timing.json  # the pipeline's measured time, quoted when it timed these runs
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
      - results/power.md:
          cache: false
      - results/per_seed.csv:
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
      - results/fig_training.png:
          cache: false
      - results/fig_training.pdf:
          cache: false
      - results/report.html:  # the whole report in one self-contained page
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
