"""voxlens: explore volumetric scans without being blinded by occlusion.

The library's jobs for scripts and notebooks: the same calls as the `voxlens` CLI, with volumes,
frames and meshes as numpy arrays. See apps/python/README.md.
"""
import numpy as np

from ._voxlens import Camera, Error, Lens, LensParams, Selection, TransferFunction, Volume, __version__, encode_png, ingest, kde, open, synth, write_mesh

__all__ = ["Camera", "Error", "Image", "Lens", "LensParams", "Selection", "TransferFunction", "Volume", "__version__", "encode_png", "ingest", "kde", "open", "synth", "write_mesh"]


class Image(np.ndarray):
    """A rendered frame: an (h, w, 4) premultiplied RGBA array (uint8 or float32) that Jupyter
    shows as the PNG the CLI writes of it."""

    def _repr_png_(self):
        return encode_png(np.asarray(self))
