"""contained.py's verdicts, on real sanitizer reports from the fuzz build (reports/) and on copies
of them changed where the verdict must change: whose code is at fault, whether a trial child
runs it first, the kind of finding."""
import pathlib
import re
import subprocess
import sys

HERE = pathlib.Path(__file__).parent
# The fuzz build these reports came from had its sources here; contained.py takes it as given.
SOURCES = "/work/main"
DICOM_TRIALS = ["voxlens::findDicomSeries(", "voxlens::(anonymous namespace)::readSlice("]
# Frames as the fuzz build's reports write them, after their numbers.
OURS = "0x7f6e22670000 in voxlens::ingest_internal::checkDicomLayout() /work/main/ingest/src/DicomLayout.cpp:12:3"
MEMCPY = "0x55b158e00000 in __asan_memcpy (/work/main/build-fuzz/tests/fuzz/fuzz-dicom+0x4a1b2c)"
MALLOC = "0x55b158e10000 in malloc (/work/main/build-fuzz/tests/fuzz/fuzz-dicom+0x4d1b2c)"
FRAME_NUMBER = re.compile(r"^\s*#\d+ ")


def report(name):
    return (HERE / "reports" / name).read_text()


GDCM = report("gdcm-rle-segv.txt")
GDCM_FRAMES = [FRAME_NUMBER.sub("", line) for line in GDCM.splitlines() if FRAME_NUMBER.match(line)]


def stack(frames):
    return "".join("    #%d %s\n" % (n, frame) for n, frame in enumerate(frames))


def like_gdcm(frames):
    """The real GDCM report with its stack replaced by frames."""
    lines = GDCM.splitlines(keepends=True)
    first = next(i for i, line in enumerate(lines) if FRAME_NUMBER.match(line))
    return "".join(lines[:first]) + stack(frames) + "".join(lines[first + len(GDCM_FRAMES):])


def verdict(tmp_path, text, trials=DICOM_TRIALS):
    log = tmp_path / "fuzz.log"
    log.write_text("INFO: Seed: 1\n#41\tINITED cov: 2035\n" + text)
    run = subprocess.run([sys.executable, str(HERE / "contained.py"), str(log), SOURCES] + trials,
                         capture_output=True, text=True)
    return run.returncode, run.stdout.strip()


def test_a_gdcm_crash_under_a_trial_function_is_contained(tmp_path):
    assert verdict(tmp_path, like_gdcm(GDCM_FRAMES)) == (0, "contained: AddressSanitizer: SEGV, in gdcm::RLECodec::DecodeByStreams "
                                                             "(/lib/x86_64-linux-gnu/libgdcmMSFF.so.3.0+0x1d08ea)")


def test_a_gdcm_assertion_is_judged_by_the_frame_under_abort(tmp_path):
    assert verdict(tmp_path, report("gdcm-jpeg-assert-abrt.txt")) == (
        0, "contained: AddressSanitizer: ABRT, in gdcm::JPEGCodec::GetHeaderInfo (/lib/x86_64-linux-gnu/libgdcmMSFF.so.3.0+0x1df28b)")


def test_a_crash_in_voxlens_code_is_a_finding(tmp_path):
    assert verdict(tmp_path, like_gdcm([OURS] + GDCM_FRAMES[1:]))[0] == 1


def test_a_library_crash_no_trial_child_runs_first_is_a_finding(tmp_path):
    assert verdict(tmp_path, GDCM, ["voxlens::readMetaImage("])[0] == 1


def test_runtime_frames_are_passed_over_to_the_code_that_called_them(tmp_path):
    assert verdict(tmp_path, like_gdcm([MEMCPY] + GDCM_FRAMES))[0] == 0
    assert verdict(tmp_path, like_gdcm([MEMCPY, OURS] + GDCM_FRAMES))[0] == 1


def test_undefined_behaviour_hangs_and_huge_allocations_are_always_findings(tmp_path):
    for mark in ("/work/main/ingest/src/Dicom.cpp:12:3: runtime error: shift exponent 40\n",
                 "ALARM: working on the last Unit for 10 seconds\n",
                 "==1== ERROR: libFuzzer: out-of-memory (malloc(4294967296))\n"):
        assert verdict(tmp_path, mark + GDCM)[0] == 1


def test_a_leak_is_contained_only_if_every_leak_is(tmp_path):
    def leaks(*stacks):
        return ("==7==ERROR: LeakSanitizer: detected memory leaks\n\n" +
                "".join("Direct leak of 64 byte(s) in 1 object(s) allocated from:\n" + stack([MALLOC] + frames) + "\n"
                        for frames in stacks) +
                "SUMMARY: AddressSanitizer: 128 byte(s) leaked in 2 allocation(s).\n")
    assert verdict(tmp_path, leaks(GDCM_FRAMES, GDCM_FRAMES))[0] == 0
    assert verdict(tmp_path, leaks(GDCM_FRAMES, [OURS] + GDCM_FRAMES[1:]))[0] == 1
