"""Speed: timings of the code paths behind the defaults (matching, PnP, workers, U-Net precision,
batch prefetching, fields, rendering, the grid's blend, dataset generation), the candidates side
by side in one run."""
