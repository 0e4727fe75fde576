"""The synthetic twin of the Trip data set: ray-cast construction-site floors, seen by a Kinect 2.

The real frames cannot be downloaded here, so the default data set is rendered. Each of the four
floors is a room with pillars and clutter laid out once; frames are views of it from a tripod at
about 1.8 m. Colour comes from textured, lit surfaces; depth from a simulated Kinect 2 (range
0.5-4.5 m, noise growing with distance, holes on dark or shiny surfaces and at depth edges, and a
coarser sensor grid, so thin cables vanish from depth). Labels follow the labellers' rule: an
object lower than 0.5 m above the ground is a trip hazard, and only its visible pixels count.
The same object kinds, in the same colours, appear as hazards and as non-hazards (a ladder lying
or standing, a pipe on the floor or on a trestle). Files are written in the real layout.

Modules, in the order they build on each other: `scene`, `objects`, `raycast`, `sensor`,
`floors`, `writer`.
"""

from .floors import (
    FLOORS,
    PALETTES,
    TEXTURES,
    FloorStyle,
    build_floor,
    camera_for_frame,
    floor_style,
)
from .objects import bucket, cable, ladder, pallets, paper_roll, pillar, pipe, plank, trestle
from .raycast import Render, render
from .scene import (
    CONCRETE,
    DEFAULT_FRAMES,
    DEPTH_SENSOR_SCALE,
    DEPTH_UNIT_M,
    HAZARD_HEIGHT_M,
    KINECT_RANGE_M,
    METAL,
    NEAR_M,
    PAPER_FLOOR_LIMIT_M,
    PLASTER,
    PLASTIC,
    RUBBER,
    SEQUENCES,
    SYNTH_VERSION,
    WOOD,
    Camera,
    Light,
    Material,
    Part,
    Scene,
    SceneObject,
    box,
    cylinder,
    look,
    rot_x,
    rot_y,
    rot_z,
)
from .sensor import depth_noise_sigma, label, sense_depth, shade
from .writer import (
    TwinSpec,
    cached_twin,
    floor_scene,
    frame_names,
    generate,
    remove_dead_partials,
    render_frame,
    twin_camera,
    twin_folder,
    write_frame,
    write_label_mat,
    write_previews,
)

__all__ = [
    "SYNTH_VERSION",
    "HAZARD_HEIGHT_M",
    "SEQUENCES",
    "DEFAULT_FRAMES",
    "DEPTH_UNIT_M",
    "KINECT_RANGE_M",
    "DEPTH_SENSOR_SCALE",
    "NEAR_M",
    "PAPER_FLOOR_LIMIT_M",
    "CONCRETE",
    "WOOD",
    "METAL",
    "PLASTIC",
    "PLASTER",
    "RUBBER",
    "Material",
    "Part",
    "SceneObject",
    "Light",
    "Scene",
    "Camera",
    "look",
    "rot_y",
    "rot_x",
    "rot_z",
    "box",
    "cylinder",
    "pallets",
    "plank",
    "pipe",
    "paper_roll",
    "bucket",
    "cable",
    "ladder",
    "trestle",
    "pillar",
    "Render",
    "render",
    "shade",
    "depth_noise_sigma",
    "sense_depth",
    "label",
    "PALETTES",
    "TEXTURES",
    "FloorStyle",
    "FLOORS",
    "floor_style",
    "build_floor",
    "camera_for_frame",
    "TwinSpec",
    "render_frame",
    "floor_scene",
    "frame_names",
    "write_frame",
    "write_label_mat",
    "generate",
    "remove_dead_partials",
    "twin_folder",
    "cached_twin",
    "twin_camera",
    "write_previews",
]
