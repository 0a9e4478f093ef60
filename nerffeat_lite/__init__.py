"""nerffeat-lite: NeRF-Feat 6D object pose estimation, taught on tiny synthetic objects on a CPU.

Modules, one idea each: `cameras` (rays, projection), `crops` (square crops, K updates), `poses`
(weak labels: relative poses and the anchor), `sampling` (near/far, stratified intervals),
`volume_rendering` (weights and compositing), `render_image`, `fields`, `bop` (dataset reader,
results CSV), `config` (quick/full presets), `cache`, `report`, `series` (headless runner).
"""

__version__ = "0.1.0"
