"""Volume rendering: where to sample along rays, compositing, and whole images from a field."""
