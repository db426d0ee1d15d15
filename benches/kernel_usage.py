#!/usr/bin/env python3
"""Registers, spills and instruction counts of the kernels NVIDIA's Vulkan
driver compiled, read from its shader disk cache (a device-machine probe).

Why: the listed step is latency-bound (benches/RESULTS.md) and how many
threads an SM keeps in flight depends on the registers a kernel takes,
which wgpu does not report. NVIDIA's driver keeps the machine code of the
pipelines it compiles in its disk cache (run hexpack with
__GL_SHADER_DISK_CACHE_PATH=DIR and __GL_SHADER_DISK_CACHE_SKIP_CLEANUP=1);
where the entries hold plain CUDA ELF images (e_machine 190), this carves
them out and asks cuobjdump for each function's resource usage and counts
the local-memory (spill) instructions in its SASS. Where the cache holds no
plain image (compressed or another format), it says so and shows the first
bytes of each entry, so the next attempt knows what it is looking at.

usage: kernel_usage.py CACHE_DIR [CUOBJDUMP]
"""
import os
import struct
import subprocess
import sys
import tempfile

EM_CUDA = 190


def elf_images(blob):
    """(offset, bytes) of each whole little-endian ELF64 CUDA image in blob."""
    at = 0
    while True:
        at = blob.find(b"\x7fELF\x02\x01", at)
        if at < 0:
            return
        head = blob[at:at + 64]
        if len(head) == 64 and struct.unpack_from("<H", head, 0x12)[0] == EM_CUDA:
            phoff, shoff = struct.unpack_from("<QQ", head, 0x20)
            phentsize, phnum, shentsize, shnum = struct.unpack_from("<HHHH", head, 0x36)
            end = max(shoff + shentsize * shnum, phoff + phentsize * phnum)
            if 64 <= end <= len(blob) - at:
                yield at, blob[at:at + end]
                at += end
                continue
        at += 4


def run(tool, *args):
    done = subprocess.run([tool, *args], capture_output=True, text=True)
    return done.stdout + done.stderr


def main():
    if len(sys.argv) < 2:
        print(__doc__.strip().splitlines()[-1])
        return 2
    root = sys.argv[1]
    tool = sys.argv[2] if len(sys.argv) > 2 else "cuobjdump"
    entries = []
    for base, _, names in os.walk(root):
        for name in names:
            path = os.path.join(base, name)
            with open(path, "rb") as f:
                entries.append((path, f.read()))
    print(f"{len(entries)} cache entries under {root}")
    found = 0
    with tempfile.TemporaryDirectory() as tmp:
        for path, blob in entries:
            for at, image in elf_images(blob):
                found += 1
                cubin = os.path.join(tmp, f"k{found}.cubin")
                with open(cubin, "wb") as f:
                    f.write(image)
                usage = [l.strip() for l in run(tool, "--dump-resource-usage", cubin).splitlines() if "REG" in l or "Function" in l]
                sass = run(tool, "--dump-sass", cubin)
                spills = sum(1 for l in sass.splitlines() if " STL" in l or " LDL" in l)
                instructions = sum(1 for l in sass.splitlines() if l.strip().startswith("/*") and "*/" in l and ";" in l)
                print(f"== {os.path.relpath(path, root)} @{at}: {len(image)} bytes, {instructions} instructions, {spills} local loads/stores")
                for l in usage:
                    print("   " + l)
    if found == 0:
        print("no CUDA ELF image found; the entries begin:")
        for path, blob in entries[:40]:
            print(f"   {os.path.relpath(path, root)} ({len(blob)} bytes): {blob[:32].hex()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
