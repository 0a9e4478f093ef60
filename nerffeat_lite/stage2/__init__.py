"""Stage 2: surface points, augmentation, the U-Net and the feature field trained with InfoNCE."""
