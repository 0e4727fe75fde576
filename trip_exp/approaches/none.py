"""No fusion (Table I's "None" rows, and Table II's HHA and colour): one FCN-32s on one
modality."""

from __future__ import annotations

from trip_exp.models import FCN32s

from . import Approach


def build(cfg):
    modality = cfg.modality.name
    source = "rgb" if modality == "rgb" else "hha"  # the net its weights come from
    return FCN32s(
        int(cfg.modality.channels), float(cfg.model.width), float(cfg.model.dropout), source=source
    )


APPROACH = Approach(
    name="none",
    label="None",
    text="No fusion: one FCN-32s (VGG16) on {stream}",
    build=build,
    modalities=("rgb", "d", "hha"),
    streams=1,
)
