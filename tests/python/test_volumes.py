"""Volumes from Python: numpy in and out, facts, files, errors, lifetimes."""
import gc

import numpy as np
import pytest
import voxlens

from conftest import run_cli


def test_numpy_round_trips_exactly_whatever_the_layout_and_type():
    values = np.random.default_rng(7).integers(-1000, 3000, size=(9, 17, 23)).astype(np.int16)
    for array in (values, np.asfortranarray(values), values.astype(np.float64), values[:, ::-1, :]):
        volume = voxlens.Volume.from_numpy(array, spacing=(0.5, 0.7, 2.0), origin=(1, 2, 3), threshold=-2000)
        assert volume.dims == (23, 17, 9) and volume.shape == (9, 17, 23)
        assert np.array_equal(volume.to_numpy(), np.asarray(array, dtype=np.float32))
    volume = voxlens.Volume.from_numpy(values, threshold=-2000)
    # A region is an inclusive index box ((x0, y0, z0), (x1, y1, z1)).
    assert np.array_equal(volume.to_numpy(((2, 3, 4), (10, 12, 8))), values[4:9, 3:13, 2:11])


def test_voxel_ijk_sits_where_origin_axes_and_spacing_place_it(tmp_path):
    axes = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # columns: directions of x, y, z
    volume = voxlens.Volume.from_numpy(np.ones((4, 5, 6), np.float32), spacing=(0.5, 2.0, 3.0), origin=(10, -5, 7),
                                       axes=axes, units="HU", modality="CT")
    assert volume.spacing == (0.5, 2.0, 3.0) and volume.origin == (10, -5, 7)
    assert np.array_equal(volume.axes, axes)
    assert (volume.units, volume.modality) == ("HU", "CT")
    # The facts survive a file, and `voxlens info` reads the same ones.
    volume.save(tmp_path / "v.vdb")
    again = voxlens.open(tmp_path / "v.vdb")
    assert (again.dims, again.spacing, again.origin) == (volume.dims, volume.spacing, volume.origin)
    info = run_cli("info", tmp_path / "v.vdb")
    assert "6 x 5 x 4" in info or "6x5x4" in info, info


def test_ingest_reads_a_scan_as_the_cli_does(tmp_path, shared_data):
    scan = shared_data / "dicom" / "ct_philips_phantom_s2010"
    run_cli("ingest", scan, "-o", tmp_path / "cli.vdb", "-q")
    cli = voxlens.open(tmp_path / "cli.vdb")
    fractions = []
    mine = voxlens.ingest(scan, quiet=True, progress=fractions.append)
    assert (mine.dims, mine.spacing, mine.origin, mine.frame, mine.range) == (cli.dims, cli.spacing, cli.origin, cli.frame, cli.range)
    assert (mine.units, mine.modality) == ("HU", "CT")
    assert np.array_equal(mine.axes, cli.axes)
    assert np.array_equal(mine.to_numpy(), cli.to_numpy())
    assert fractions == sorted(fractions) and fractions[-1] == pytest.approx(1.0)


def test_synthetic_volumes_carry_their_labels():
    bag = voxlens.synth("baggage", 64)
    assert bag.labels[9] == "shuriken"
    assert bag.modality == "baggage-CT" and bag.units == "HU"
    counts, lo, hi = bag.histogram
    assert counts.sum() == 64 ** 3 and lo <= bag.range[0] and hi >= bag.range[1]


def test_a_progress_callback_that_raises_ends_the_job_with_its_exception():
    class Stop(Exception):
        pass

    def stop(fraction):
        raise Stop()

    with pytest.raises(Stop):
        voxlens.synth("flow", 64, progress=stop)


@pytest.mark.parametrize("call, message", [
    (lambda: voxlens.Volume.from_numpy(np.zeros((4, 4, 4), np.complex64)), "is not a real number type"),
    (lambda: voxlens.Volume.from_numpy(np.zeros((4, 4), np.float32)), "has 2 dimensions; a volume needs 3"),
    (lambda: voxlens.Volume.from_numpy(np.zeros((4, 0, 4), np.float32)), "has an empty or absurd side"),
    (lambda: voxlens.Volume.from_numpy(np.zeros((4, 4, 4), np.float32), spacing=(1, -1, 1)), "is not a positive size per voxel"),
    (lambda: voxlens.Volume.from_numpy(np.full((4, 4, 4), np.nan, np.float32)), "voxels are NaN"),
    (lambda: voxlens.open("/no/such/scan.vdb"), "/no/such/scan.vdb: no such file"),
    (lambda: voxlens.ingest(["/no/such/scan.mhd"]), "/no/such/scan.mhd"),
    (lambda: voxlens.synth("teapot", 64), "synthetic case 'teapot' is unknown"),
    (lambda: voxlens.synth("baggage", 8), "must be in 32..2048"),
    (lambda: voxlens.kde([np.zeros((3, 2))]), "each polyline must be an (n, 3) array"),
])
def test_bad_input_is_a_voxlens_error_with_the_clis_message(call, message):
    with pytest.raises(voxlens.Error, match=None) as error:
        call()
    assert message in str(error.value)
    assert isinstance(error.value, ValueError)


def test_what_a_volume_made_outlives_it():
    volume = voxlens.synth("baggage", 64)
    image = volume.render(size=(64, 36))
    points, triangles, normals = volume.mesh(2000.0)
    array = volume.to_numpy()
    copy = (image.copy(), points.copy(), triangles.copy(), array.copy())
    del volume
    gc.collect()
    for made, kept in zip((image, points, triangles, array), copy):
        assert np.array_equal(made, kept)
