#!/usr/bin/env python3
"""contained.py LOG SOURCE_DIR TRIAL_FUNCTION...: is the finding a libFuzzer run reported in LOG a
crash that voxlens contains for users? Prints one line naming it and exits 0 if so, exits 1 if not.

The readers of DICOM, .vdb and NIfTI files run their library calls on each file in a forked child
first (sparse/Sandbox.h): a crash of GDCM and its codecs, OpenVDB or the NIfTI library there
reaches the user as a one-line error. The fuzz build parses in-process, where the same crash ends
the run. It is contained when the code at fault lies outside voxlens' sources (SOURCE_DIR), in a
library, and the stack passes through one of the TRIAL_FUNCTIONs: the functions whose every call
the child makes first (their names' beginnings, such as "voxlens::findDicomSeries(").
The code at fault is named by the first frame of the report's stack outside the C and C++
runtimes, the sanitizers and libFuzzer. For a leak report, every leak's stack must be contained.
Never contained: an undefined behaviour (the libraries are not instrumented), a hang (a user's
trial child would hang too) and an allocation past the limit (voxlens refuses absurd sizes)."""
import re
import sys

RUNTIME_FUNCTIONS = ("__asan", "__interceptor", "__sanitizer", "__ubsan", "__lsan", "__libc", "__GI_", "__assert",
                     "__pthread", "pthread_kill", "raise", "abort", "__restore_rt", "fuzzer::", "malloc", "calloc",
                     "realloc", "free", "operator new", "operator delete")
RUNTIME_PLACES = ("/libc.so", "/libstdc++.so", "/libgcc_s.so", "/libm.so", "/usr/include/c++/", "compiler-rt/",
                  "<unknown module>")
NEVER_CONTAINED = ("runtime error:", "ALARM: working on the last Unit", "out-of-memory", "fuzz target exited",
                   "overwrites its const input")
FRAME = re.compile(r"^\s*#(\d+) 0x[0-9a-f]+ (.*)$")


def frame_parts(rest):
    """(function, place) of a frame's text after its address: "in f(int) (/lib/libx.so+0x1f)" or
    "in f(int) /src/file.cpp:12:5" or "(/lib/libx.so+0x1f)"."""
    rest = re.sub(r" \(BuildId: [0-9a-f]+\)$", "", rest)
    split = rest.rfind(" (") if rest.endswith(")") else rest.rfind(" ")
    function, place = (rest[:split], rest[split + 1:]) if split >= 0 else ("", rest)
    return (function[3:] if function.startswith("in ") else function), place


def without_parameters(function):
    """f(int, char) const -> f; gdcm::Attribute<(unsigned short)40>::GetValue() -> gdcm::Attribute<...>::GetValue."""
    depth = 0
    for at in range(len(function) - 1, -1, -1):
        depth += {")": 1, "(": -1}.get(function[at], 0)
        if depth == 0 and function[at] == "(":
            return function[:at]
    return function


def stacks(report):
    """The report's stacks, each a list of (function, place); a stack starts at frame #0."""
    found = []
    for line in report.splitlines():
        match = FRAME.match(line)
        if not match:
            continue
        if match.group(1) == "0":
            found.append([])
        if found:
            found[-1].append(frame_parts(match.group(2)))
    return found


def at_fault(stack):
    for function, place in stack:
        if not function.startswith(RUNTIME_FUNCTIONS) and not any(part in place for part in RUNTIME_PLACES):
            return function, place
    return None


def contained(stack, source_dir, trial_functions):
    fault = at_fault(stack)
    return (fault is not None and source_dir not in fault[1]
            and any(function.startswith(trial_functions) for function, _ in stack))


def verdict(log, source_dir, trial_functions):
    """The line naming a contained crash, or None."""
    start = max(log.rfind("==ERROR: "), log.rfind("== ERROR: "))
    if start < 0 or any(mark in log for mark in NEVER_CONTAINED):
        return None
    report = log[start:]
    found = stacks(report)
    judged = found if "LeakSanitizer" in report.splitlines()[0] else found[:1]
    if not judged or not all(contained(stack, source_dir, trial_functions) for stack in judged):
        return None
    summary = next((line for line in report.splitlines() if line.startswith("SUMMARY: ")), "SUMMARY: a crash")
    words = summary.split()
    kind = " ".join(words[1:]) if "leaked" in summary else " ".join(words[1:3])
    function, place = at_fault(judged[0])
    return "contained: %s, in %s %s" % (kind, without_parameters(function), place)


def main():
    with open(sys.argv[1], errors="replace") as log:
        line = verdict(log.read(), sys.argv[2], tuple(sys.argv[3:]))
    if line is None:
        return 1
    print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
