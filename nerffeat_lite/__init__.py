"""nerffeat-lite: NeRF-Feat 6D object pose estimation, taught on tiny synthetic objects on a CPU.

The public API (`nerffeat_lite.pipeline`)::

    import nerffeat_lite
    run = nerffeat_lite.fit(dataset_dir, obj_id)       # stage 1 + stage 2 on weak labels
    run.save("runs/obj")                               # later: nerffeat_lite.load_run("runs/obj")
    prediction = run.predict(image, K)                 # pose (4, 4), score, seconds per step

The subpackages follow the pipeline:

- `geometry`: cameras, square crops, weak-label poses, the bounding volume, meshes.
- `rendering`: ray sampling, volume rendering, whole images from a field.
- `fields`: the density, colour and feature fields (grid, the paper's MLP, SIREN).
- `bop`: reading and writing BOP datasets and results, with one-line errors.
- `stage1`: fit the NeRF (density + colour); `stage2`: the feature field and U-Net (InfoNCE).
- `inference`: matches to the feature cloud, PnP-RANSAC, the pose estimator.
- `evaluation`: BOP pose metrics and scoring (the only code that reads the CAD model).
- `baselines`: coordinate regression and one-stage training; `experiments`: ablation rows,
  the notebook series runner, figures.

Top-level modules: `pipeline` (the API), `run_folder`, `config` (presets), `settings`, `views`,
`cache`, `checkpoints`, `atomic`, `errors`, `cli`.
"""

from nerffeat_lite.pipeline import Prediction, Run, fit, load_run

__all__ = ["Prediction", "Run", "__version__", "fit", "load_run"]

__version__ = "0.1.0"
