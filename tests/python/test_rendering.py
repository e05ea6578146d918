"""Frames and meshes from Python against the CLI's for the same arguments."""
import json
import pathlib
import re
import subprocess
import sys

import numpy as np
import pytest
import voxlens

from conftest import run_cli


def test_a_frame_is_the_clis_png_pixel_for_pixel(bag, tmp_path):
    volume = voxlens.open(bag)
    for tf, cli_tf in ((None, []), (voxlens.TransferFunction.named("baggage", 4.0), ["--preset", "4"]),
                       (voxlens.TransferFunction.ct("bone"), ["--tf", "ct:bone"])):
        image = volume.render(size=(320, 180), tf=tf)
        run_cli("render", bag, "--size", "320x180", *cli_tf, "-o", tmp_path / "cli.png")
        assert voxlens.encode_png(image) == (tmp_path / "cli.png").read_bytes()
    # A camera turned in Python and saved is the CLI's --camera.
    camera = voxlens.Camera.opening(volume, azimuth=60, elevation=10)
    camera.orbit(15, -5)
    camera.save(tmp_path / "camera.json")
    run_cli("render", bag, "--size", "320x180", "--camera", tmp_path / "camera.json", "--shading", "off", "-o", tmp_path / "cli.png")
    image = volume.render(camera=voxlens.Camera.load(tmp_path / "camera.json"), size=(320, 180), shading=False)
    assert voxlens.encode_png(image) == (tmp_path / "cli.png").read_bytes()


def test_frames_are_premultiplied_rgba_and_show_in_jupyter(bag):
    volume = voxlens.open(bag)
    image = volume.render(size=(160, 90))
    assert isinstance(image, voxlens.Image) and image.shape == (90, 160, 4) and image.dtype == np.uint8
    floats = volume.render(size=(160, 90), dtype="float32")
    assert floats.dtype == np.float32 and floats.max() <= 1.0
    assert np.abs(np.rint(floats * 255) - image).max() <= 1
    assert np.all(image[..., :3] <= image[..., 3:4])  # premultiplied: colour never above opacity
    assert image._repr_png_().startswith(b"\x89PNG\r\n\x1a\n")


def test_hiding_a_selection_is_the_clis_hide(bag, tmp_path):
    # The most opaque pixel of the view shows some object.
    y, x = np.unravel_index(np.argmax(voxlens.open(bag).render(size=(320, 180))[..., 3]), (180, 320))
    selection = tmp_path / "object.vdb"
    run_cli("select", bag, "--pixel", x, y, "--size", "320x180", "-o", selection)
    run_cli("render", bag, "--size", "320x180", "--hide", selection, "-o", tmp_path / "cli.png")
    image = voxlens.open(bag).render(size=(320, 180), hide=[selection])
    assert voxlens.encode_png(image) == (tmp_path / "cli.png").read_bytes()
    assert not np.array_equal(image, voxlens.open(bag).render(size=(320, 180)))


def test_a_mesh_is_the_clis_mesh(bag, tmp_path):
    points, triangles, normals = voxlens.open(bag).mesh(2000.0)
    printed = run_cli("mesh", bag, "--iso", "2000", "-o", tmp_path / "m.ply")
    count = lambda name: int(re.search(name + r"\s+([\d,]+)", printed).group(1).replace(",", ""))
    assert (len(points), len(triangles)) == (count("points"), count("triangles"))
    a, b, c = (points[triangles[:, k]].astype(np.float64) for k in range(3))
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum()
    assert abs(area - float(re.search(r"area\s+([\d.e+]+)", printed).group(1))) < 1e-4 * area
    assert np.allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-5)
    assert triangles.max() < len(points)
    # Written from Python, it is the CLI's file byte for byte.
    voxlens.write_mesh(tmp_path / "mine.ply", points, triangles, normals)
    assert (tmp_path / "mine.ply").read_bytes() == (tmp_path / "m.ply").read_bytes()
    with pytest.raises(voxlens.Error, match="triangle corner .* is not a point"):
        voxlens.write_mesh(tmp_path / "bad.ply", points, triangles + len(points), normals)
    with pytest.raises(voxlens.Error, match="unknown mesh format"):
        voxlens.write_mesh(tmp_path / "m.dae", points, triangles, normals)
    assert not (tmp_path / "bad.ply").exists()


def test_kde_of_arrays_is_the_density_of_the_same_lines_from_a_file(tmp_path):
    # Two straight lines, also written as a legacy VTK polydata file the CLI reads.
    lines = [np.array([[0, 0, 0], [40, 0, 0]], np.float32), np.array([[0, 10, 5], [0, 30, 5], [20, 30, 5]], np.float32)]
    text = ["# vtk DataFile Version 3.0", "lines", "ASCII", "DATASET POLYDATA", "POINTS 5 float"]
    text += [" ".join(map(str, p)) for line in lines for p in line]
    text += ["LINES 2 7", "2 0 1", "3 2 3 4"]
    (tmp_path / "lines.vtk").write_text("\n".join(text) + "\n")
    run_cli("ingest", tmp_path / "lines.vtk", "--kde", "--resolution", "48", "--radius", "2", "-o", tmp_path / "cli.vdb")
    mine = voxlens.kde(lines, resolution=48, radius=2)
    cli = voxlens.open(tmp_path / "cli.vdb")
    assert (mine.dims, mine.spacing, mine.origin) == (cli.dims, cli.spacing, cli.origin)
    assert np.allclose(mine.to_numpy(), cli.to_numpy(), rtol=1e-6, atol=1e-9)
    # The filters, as --min-length and --bbox: the 40 mm line alone (the other is 40 mm too, but
    # lies outside the box), and nothing left above 50 mm.
    run_cli("ingest", tmp_path / "lines.vtk", "--kde", "--resolution", "48", "--radius", "2", "--bbox", -1, -1, -1, 41, 1, 1,
            "-o", tmp_path / "boxed.vdb")
    boxed = voxlens.kde(lines, resolution=48, radius=2, bbox=((-1, -1, -1), (41, 1, 1)))
    assert np.allclose(boxed.to_numpy(), voxlens.open(tmp_path / "boxed.vdb").to_numpy(), rtol=1e-6, atol=1e-9)
    assert np.allclose(boxed.to_numpy(), voxlens.kde(lines[:1], resolution=48, radius=2).to_numpy(), rtol=1e-6, atol=1e-9)
    with pytest.raises(voxlens.Error, match="no polyline is left after the minimum length and the box"):
        voxlens.kde(lines, resolution=48, radius=2, min_length=50)


def test_the_flight_density_example_draws_the_traffic(shared_data, tmp_path):
    example = pathlib.Path(__file__).parents[2] / "apps" / "python" / "examples" / "flight_density.py"
    out = tmp_path / "zurich.png"
    done = subprocess.run([sys.executable, example, shared_data / "trajectories" / "zurich_airport.json.gz", out],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "10 flights of 10 aircraft" in done.stdout
    shown = int(re.search(r"(\d+) of 230400 pixels show traffic", done.stdout).group(1))
    assert 2000 < shown < 100000  # trails, not an empty or a filled frame
    assert out.read_bytes().startswith(b"\x89PNG")


def test_a_selection_has_the_clis_facts_and_file(bag, tmp_path):
    volume = voxlens.open(bag)
    y, x = np.unravel_index(np.argmax(volume.render(size=(320, 180))[..., 3]), (180, 320))
    printed = json.loads(run_cli("select", bag, "--pixel", x, y, "--size", "320x180", "--json", "-o", tmp_path / "cli.vdb"))
    selection = volume.select(pixel=(x, y), size=(320, 180))
    assert selection.voxels == printed["voxels"] and selection.voxels == len(selection.coordinates())
    assert selection.pick["voxel"] == tuple(printed["pick"]["voxel"])
    for name in ("volume_mm3", "min", "mean", "max", "std"):
        assert getattr(selection, name) == pytest.approx(printed[name], rel=1e-6)
    assert selection.bounds_voxels == tuple(map(tuple, printed["bounds_voxels"]))
    assert selection.centroid_mm == pytest.approx(printed["centroid_mm"])
    # The boolean array holds the same voxels as the coordinates.
    mask = selection.to_numpy()
    assert mask.sum() == selection.voxels
    assert np.all(mask[tuple(selection.coordinates()[:, ::-1].T)])
    # Saved, it is the CLI's file: hiding either gives the same frame.
    selection.save(tmp_path / "mine.vdb")
    frames = [volume.render(size=(320, 180), hide=[tmp_path / name]) for name in ("cli.vdb", "mine.vdb")]
    assert np.array_equal(*frames)
    # A pixel that shows nothing is the CLI's error.
    with pytest.raises(voxlens.Error, match="the ray meets nothing visible"):
        volume.select(pixel=(0, 0), size=(320, 180))
    # The selection keeps its volume alive.
    del volume
    assert selection.to_numpy().sum() == selection.voxels


def test_the_lens_stereo_and_surface_are_the_clis(bag, tmp_path):
    volume = voxlens.open(bag)
    y, x = np.unravel_index(np.argmax(volume.render(size=(320, 180))[..., 3]), (180, 320))
    cli = lambda *options: (run_cli("render", bag, "--size", "320x180", *options, "-o", tmp_path / "cli.png"),
                            (tmp_path / "cli.png").read_bytes())
    printed, png = cli("--lens", x, y, "--radius", 30, "--auto")
    image = volume.render(size=(320, 180), lens=voxlens.Lens(center=(x, y), radius=30, auto=True))
    assert voxlens.encode_png(image) == png
    # The parameters it chose, as the CLI prints them (4 significant digits).
    t_min, beta = (float(re.search(name + r" ([\d.e+-]+)", printed).group(1)) for name in ("t_min", "beta"))
    assert image.lens.t_min == pytest.approx(t_min, rel=1e-3) and image.lens.beta == pytest.approx(beta, rel=1e-3)
    # What auto chose, given back as numbers (as the viewer hands its lens to the CLI), is the same lens.
    chosen = image.lens
    again = voxlens.Lens(center=chosen.center, radius=chosen.radius, alpha=chosen.alpha, beta=chosen.beta,
                         t_min=chosen.t_min, gap=chosen.gap, pulse=chosen.pulse, rotation=chosen.rotation,
                         blend=chosen.blend)
    assert chosen.pulse is not None and len(chosen.rotation) == 4 and chosen.blend == 8
    assert voxlens.encode_png(volume.render(size=(320, 180), lens=again)) == png
    _, png = cli("--lens", x, y, "--radius", 30, "--tmin", 200, "--beta", 0.5, "--alpha", 0.2, "--lens-axis", 10, -5)
    lens = voxlens.Lens(center=(x, y), radius=30, t_min=200, beta=0.5, alpha=0.2, axis=(10, -5))
    assert voxlens.encode_png(volume.render(size=(320, 180), lens=lens)) == png
    _, png = cli("--stereo", "--eye-separation", 12)
    assert voxlens.encode_png(volume.render(size=(320, 180), stereo=True, eye_separation=12)) == png
    _, png = cli("--surface", 2000)
    assert voxlens.encode_png(volume.render(size=(320, 180), surface=2000)) == png
    _, png = cli("--surface", 2000, "--surface-only")
    assert voxlens.encode_png(volume.render(size=(320, 180), surface=2000, surface_only=True)) == png


def test_brushes_best_view_and_turntables_are_the_clis(bag, tmp_path):
    volume = voxlens.open(bag)
    y, x = np.unravel_index(np.argmax(volume.render(size=(320, 180))[..., 3]), (180, 320))
    stroke = {"mode": "range", "range": [-1000, 3000], "radius": 15, "dabs": [[int(x), int(y)], [int(x) + 10, int(y)]]}
    (tmp_path / "stroke.json").write_text(json.dumps(stroke))
    printed = run_cli("render", bag, "--size", "320x180", "--brush", tmp_path / "stroke.json", "-o", tmp_path / "cli.png")
    image = volume.render(size=(320, 180), brushes=[stroke])
    assert voxlens.encode_png(image) == (tmp_path / "cli.png").read_bytes()
    removed = int(re.search(r"removed ([\d,]+) voxels", printed).group(1).replace(",", ""))
    assert image.brushed == [{"mode": "remove", "voxels": removed}] and removed > 0
    assert voxlens.encode_png(volume.render(size=(320, 180), brushes=[tmp_path / "stroke.json"])) == (tmp_path / "cli.png").read_bytes()

    # The metal the "dense" preset shows most, seen best from another side.
    dense = voxlens.TransferFunction.named("baggage", 3.0)
    y, x = np.unravel_index(np.argmax(volume.render(size=(320, 180), tf=dense)[..., 3]), (180, 320))
    selection = volume.select(pixel=(x, y), size=(320, 180), tf=dense)
    selection.save(tmp_path / "object.vdb")
    printed = run_cli("render", bag, "--size", "160x90", "--preset", 3, "--best-view", tmp_path / "object.vdb", "-o", tmp_path / "cli.png")
    image = volume.render(size=(160, 90), tf=dense, best_view=selection)
    assert voxlens.encode_png(image) == (tmp_path / "cli.png").read_bytes()
    best = image.best_view
    assert f"{best['visible_pixels']} of {best['pixels']} pixels show the selection first ({best['visible_pixels_from_given_view']} from" in printed
    assert best["visible_pixels"] > best["visible_pixels_from_given_view"] > 0
    assert image.camera.to_json() != voxlens.Camera.opening(volume).to_json()

    run_cli("render", bag, "--size", "64x48", "--turntable", 3, "-o", tmp_path / "turn")
    frames = volume.render(size=(64, 48), turntable=3)
    assert [voxlens.encode_png(f) for f in frames] == [(tmp_path / "turn" / f"frame-00{k}.png").read_bytes() for k in range(3)]
    # Each frame keeps its own camera: the first is the view's, the others turned from it.
    assert frames[0].camera.to_json() == voxlens.Camera.opening(volume).to_json()
    assert len({f.camera.to_json() for f in frames}) == 3


def test_bad_render_options_raise_the_clis_errors(bag):
    volume = voxlens.open(bag)
    with pytest.raises(voxlens.Error, match="give t_min"):
        voxlens.Lens(center=(10, 10))
    with pytest.raises(voxlens.Error, match="not both"):
        voxlens.Lens(center=(10, 10), auto=True, t_min=3.0)
    with pytest.raises(voxlens.Error, match="auto=True chooses the gap, pulse, rotation and blend"):
        voxlens.Lens(center=(10, 10), auto=True, pulse=(1.0, 0.5))
    with pytest.raises(voxlens.Error, match="not both"):
        voxlens.Lens(center=(10, 10), auto=True, blend=4)
    with pytest.raises(voxlens.Error, match="border blend's power"):
        voxlens.Lens(center=(10, 10), t_min=3.0, blend=0.5)
    with pytest.raises(voxlens.Error, match="rotation turns the fan as axis does"):
        voxlens.Lens(center=(10, 10), t_min=3.0, axis=(5, 0), rotation=(0, 0, 0, 1))
    with pytest.raises(voxlens.Error, match="Lens: rotation is not a rotation"):
        voxlens.Lens(center=(10, 10), t_min=3.0, rotation=(0, 0, 0, 0))
    with pytest.raises(voxlens.Error, match="sigma"):
        voxlens.Lens(center=(10, 10), t_min=3.0, pulse=(1.0, 0.0))
    with pytest.raises(voxlens.Error, match="radius"):
        voxlens.Lens(center=(10, 10), radius=-1, t_min=3.0)
    with pytest.raises(voxlens.Error, match="cannot be combined with a stereo pair"):
        volume.render(size=(64, 48), lens=voxlens.Lens(center=(10, 10), t_min=100.0), stereo=True)
    with pytest.raises(voxlens.Error, match="empty mesh: no surface at iso-value 9000"):
        volume.render(size=(64, 48), surface=9000)
    with pytest.raises(voxlens.Error, match="a range brush needs"):
        volume.render(size=(64, 48), brushes=[{"mode": "range", "dabs": [[1, 2]]}])
    with pytest.raises(voxlens.Error, match="turntable takes 1 to 3600"):
        volume.render(size=(64, 48), turntable=0)


def test_a_slice_is_the_clis_slice(bag, tmp_path):
    volume = voxlens.open(bag)
    for options, cli in (({}, []), ({"axis": "coronal", "index": 40, "window": 2000}, ["--axis", "coronal", "--index", 40, "--window", 2000]),
                         ({"point": (64, 64, 64), "normal": (1, 1, 0), "level": 500}, ["--point", 64, 64, 64, "--normal", 1, 1, 0, "--level", 500])):
        image = volume.slice(**options)
        run_cli("slice", bag, *cli, "-o", tmp_path / "cli.png")
        assert voxlens.encode_png(image) == (tmp_path / "cli.png").read_bytes(), options
    # The middle axial slice of the 128^3 bag is 128 x 128, grey (r = g = b) and opaque.
    middle = volume.slice()
    assert middle.shape == (128, 128, 4) and np.all(middle[..., 3] == 255)
    assert np.array_equal(middle[..., 0], middle[..., 1]) and np.array_equal(middle[..., 1], middle[..., 2])
    with pytest.raises(voxlens.Error, match="needs both point and normal"):
        volume.slice(point=(1, 2, 3))
    with pytest.raises(voxlens.Error, match="the window must be positive"):
        volume.slice(window=0)
    with pytest.raises(voxlens.Error, match="frontal"):
        volume.slice(axis="frontal")
