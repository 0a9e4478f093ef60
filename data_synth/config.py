"""Settings of one synthetic dataset, checked when built.

Example:
    >>> SynthConfig(objects=("brick",), train_views=4, test_views=2, occluded_test_views=1)
    SynthConfig(objects=('brick',), train_views=4, test_views=2, occluded_test_views=1, \
width=160, height=120, seed=0)
"""

from dataclasses import dataclass

from data_synth.objects import OBJECT_NAMES

MIN_SIZE_PX = 32
MAX_SIZE_PX = 4096
# Width / height range. The focal length scales with the width while the object's size is set
# relative to the height, so extreme aspects would give extreme fields of view and distances.
ASPECT_RANGE = (0.5, 2.0)


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


@dataclass(frozen=True)
class SynthConfig:
    """What to generate.

    Attributes:
        objects: Object names, each from ``OBJECT_NAMES``, no repeats.
        train_views: Train images per object (random backgrounds, no occluders).
        test_views: Test images per object. 60 (40 clean, 20 occluded), so that one view moves a
            clean pose recall by 2.5 % and an occluded one by 5 % (with 30 it was 5 % and 10 %,
            and the recalls of two trainings that differed by a seed moved by up to 0.4).
        occluded_test_views: How many of the last test images carry an occluder hiding 30-50 %.
        width: Image width in pixels.
        height: Image height in pixels.
        seed: Non-negative seed; the same seed gives byte-identical files.
    """

    objects: tuple[str, ...] = OBJECT_NAMES
    train_views: int = 60
    test_views: int = 60
    occluded_test_views: int = 20
    width: int = 160
    height: int = 120
    seed: int = 0

    def __post_init__(self) -> None:
        if isinstance(self.objects, str) or not isinstance(self.objects, tuple | list):
            raise ValueError(f"objects must be a tuple of names, got {self.objects!r}")
        object.__setattr__(self, "objects", tuple(self.objects))
        if not self.objects:
            raise ValueError("objects must name at least one object")
        unknown = [name for name in self.objects if name not in OBJECT_NAMES]
        if unknown:
            raise ValueError(
                f"unknown object(s) {', '.join(map(repr, unknown))}; "
                f"choose from {', '.join(OBJECT_NAMES)}"
            )
        if len(set(self.objects)) != len(self.objects):
            raise ValueError(f"objects must not repeat, got {self.objects}")
        for name in ("train_views", "test_views", "occluded_test_views", "width", "height", "seed"):
            if not _is_int(getattr(self, name)):
                raise ValueError(f"{name} must be an int, got {getattr(self, name)!r}")
        if self.train_views < 1:
            raise ValueError(f"train_views must be >= 1, got {self.train_views}")
        if self.test_views < 1:
            raise ValueError(f"test_views must be >= 1, got {self.test_views}")
        if not 0 <= self.occluded_test_views <= self.test_views:
            raise ValueError(
                f"occluded_test_views must lie in [0, test_views={self.test_views}], "
                f"got {self.occluded_test_views}"
            )
        for name in ("width", "height"):
            size = getattr(self, name)
            if not MIN_SIZE_PX <= size <= MAX_SIZE_PX:
                raise ValueError(
                    f"{name} must lie in [{MIN_SIZE_PX}, {MAX_SIZE_PX}] px, got {size}"
                )
        aspect = self.width / self.height
        if not ASPECT_RANGE[0] <= aspect <= ASPECT_RANGE[1]:
            raise ValueError(
                f"width/height must lie in [{ASPECT_RANGE[0]}, {ASPECT_RANGE[1]}], "
                f"got {self.width}x{self.height}"
            )
        if self.seed < 0:
            raise ValueError(f"seed must be >= 0, got {self.seed}")

    @property
    def views_per_object(self) -> int:
        """Train plus test images of one object."""
        return self.train_views + self.test_views
