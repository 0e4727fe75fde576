# Late overlay: the two single-modality nets' predictions added where depth was recorded,
# colour's elsewhere. Trains nothing of its own.
name: late_overlay
streams: 2
