"""warpgran: 2D soft-disk DEM of gravitational granular flow (Mitarai 2003) on NVIDIA Warp."""

__version__ = "0.1.0"
