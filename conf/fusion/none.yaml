# No fusion: one network on one modality (Table I rows "None").
name: none
streams: 1
