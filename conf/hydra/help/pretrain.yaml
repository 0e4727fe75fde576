# `python -m trip_exp.pretraining --help`: the pretraining command, its options and cost.
app_name: trip_exp.pretraining
header: |
  trip_exp.pretraining: the twin-pretrained FCN-32s of one modality (rgb, hha or d; model=tripnet: TripNet's AlexNet), the CPU
  stand-in for the paper's NYUDv2 nets. It renders its own twin rooms (the profile's
  `pretrain.rooms`), trains with conf/optimiser/adam.yaml at `profile.pretrain.lr`, keeps the
  snapshot with the lowest validation loss (its validation mIoU recorded), and logs a run to the experiment
  trip_exp-pretrain-<profile>. Experiments with model.init=twin make these nets on first use;
  this command makes one ahead of time, or into a folder of yours. model=tripnet makes
  TripNet's AlexNet the same way (the stand-in for the ImageNet net its prototype started from).
footer: |
  == Examples ==
    python -m trip_exp.pretraining modality=hha                  # into the cache model.init=twin reads
    python -m trip_exp.pretraining -m modality=rgb,hha,d out_dir=data/pretrained   # dvc's stage
    python -m trip_exp.pretraining modality=d profile=smoke out=/tmp/d.pt
    python -m trip_exp.pretraining model=tripnet out=data/pretrained/tripnet-rgb.pt train.threads=2

  Cost: about 1.5 min a net at the cpu profile on a 2-core CPU (3000 iterations); TripNet's
  about 6 min at 2 threads, 10 at 1 (1000 iterations of 91 region crops); seconds at smoke. A net already in the cache is not remade; out= or out_dir= always writes.
  Powered by Hydra (https://hydra.cc); --hydra-help for its flags.
template: |
  ${hydra.help.header}
  == Configuration groups it reads (group=option) ==
  modality: rgb, hha, d
  model: fcn32s_vgg16, tripnet (colour only)
  profile: smoke, cpu, paper (the paper's nets are NYUDv2's: model.weights.* of an experiment)
  tracking: local, server

  == Config (override any key: profile.pretrain.iterations=500) ==
  $CONFIG

  ${hydra.help.footer}
