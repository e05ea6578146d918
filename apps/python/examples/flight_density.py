"""The flight-density case from reading to picture: ADS-B reports around Zurich airport turned
into a density volume, its colour range chosen with numpy, rendered from above and saved.

    PYTHONPATH=build/python python3 apps/python/examples/flight_density.py TRAJECTORIES OUT.png
"""
import sys

import numpy as np
import voxlens


def main(trajectories, out):
    density = voxlens.kde(trajectories, resolution=256, radius=3)
    print(density, density.attributes["flights"])
    # The busiest 1% of the traffic's voxels saturate the colour map, so single trails still show.
    values = density.to_numpy()
    top = float(np.percentile(values[values > 0], 99))
    camera = voxlens.Camera.opening(density, azimuth=20, elevation=50, zoom=1.3)
    image = density.render(camera=camera, tf=voxlens.TransferFunction.density(0.0, top), size=(640, 360))
    with open(out, "wb") as png:
        png.write(voxlens.encode_png(image))
    print(f"wrote {out}: {np.count_nonzero(image[..., 3])} of {image.shape[0] * image.shape[1]} pixels show traffic")


if __name__ == "__main__":
    main(*sys.argv[1:3])
