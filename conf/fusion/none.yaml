# No fusion: one network on one modality (Table I rows "None").
defaults:
  - /schema_fusion_none@_here_
  - _self_
name: none
