# @package _global_
# The same approach with other initialisation seeds (the twin stays the same: data.seed is its
# own), for spread over seeds in the report:
#   python -m trip_exp +sweep=seeds fusion=late_prop modality=hha
hydra:
  mode: MULTIRUN
  sweeper:
    params:
      seed: 0,1,2,3,4
