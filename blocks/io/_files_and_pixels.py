"""Helpers shared by the io blocks: paths, numbered file patterns, notices, pixel formats."""
from __future__ import annotations

import os
import re
import string
import sys
from typing import Any

import numpy as np
from servolink.runtime.api.formatting import check_format

IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".ppm", ".pgm",
                    ".webp")


def notice(block: Any, message: str) -> None:
    """One line on stderr, like the CLI's own messages (the block API has no channel)."""
    print(f"{block.path}: {message}", file=sys.stderr)


def warn(block: Any, message: str) -> None:
    print(f"warning: {block.path}: {message}", file=sys.stderr)


def resolve(path: str) -> str:
    """An absolute path; relative paths are relative to the current directory."""
    return os.path.abspath(os.path.expanduser(path))


def cwd_hint() -> str:
    return f"relative paths are relative to the current directory ({os.getcwd()})"


def check_folder(block: Any, param: str, folder: str) -> str:
    """The resolved folder, or a clear error when it is missing or not a folder."""
    full = resolve(folder)
    if not os.path.exists(full):
        parent = os.path.dirname(full)
        where = "" if os.path.isdir(parent) else f" (nor its parent {parent})"
        raise block.error(f"folder '{folder}' does not exist{where}", param=param,
                          hint=f"give an existing folder; {cwd_hint()}")
    if not os.path.isdir(full):
        raise block.error(f"'{folder}' is a file, not a folder", param=param,
                          hint="give the folder that holds the numbered images")
    return full


# -- numbered file patterns ("left_{:04d}.png") ------------------------------------------

def check_pattern(block: Any, param: str, pattern: str, need_field: bool = True) -> None:
    """A pattern holds exactly one positional integer field, in its file name part (the
    field's rule, bounded widths included, is runtime.api.formatting's)."""
    example = 'such as "left_{:04d}.png" (one {} field for the frame number)'
    check_format(pattern, {}, param=param, positional=(0, 12345))
    fields = [f for _, f, _, _ in string.Formatter().parse(pattern) if f is not None]
    if need_field and len(fields) != 1:
        raise block.error(f"{pattern!r} has {len(fields)} {{}} fields, not one", param=param,
                          hint=f"accepted: a file name {example}")
    if not need_field and fields:
        raise block.error(f"{pattern!r} has a {{}} field, but one fixed file is written",
                          param=param, hint="give a fixed file name such as \"latest.png\", "
                                            "or set last_only: false")
    first = pattern.format(0)
    if "{" in os.path.dirname(pattern):
        raise block.error(f"{pattern!r}: the number must be in the file name, not in a "
                          "folder name", param=param, hint=f"accepted: a file name {example}")
    if not first or first.endswith(("/", os.sep)):
        raise block.error(f"{pattern!r} is not a file name", param=param,
                          hint=f"accepted: a file name {example}")


def pattern_regex(pattern: str) -> re.Pattern:
    """A regex matching the file name part of a pattern, the number as group 1."""
    name = os.path.basename(pattern)
    parts = []
    for literal, field, _, _ in string.Formatter().parse(name):
        parts.append(re.escape(literal))
        if field is not None:
            parts.append(r"(\d+)")
    return re.compile("".join(parts) + r"\Z")


def numbers_on_disk(folder: str, pattern: str) -> set[int]:
    """The frame numbers n for which folder/pattern.format(n) is a file."""
    directory = os.path.join(folder, os.path.dirname(pattern))
    try:
        names = os.listdir(directory)
    except OSError:
        return set()
    regex = pattern_regex(pattern)
    base = os.path.basename(pattern)
    found = set()
    for name in names:
        match = regex.match(name)
        if match:
            n = int(match.group(1))
            if base.format(n) == name and os.path.isfile(os.path.join(directory, name)):
                found.add(n)
    return found


def describe_folder(folder: str, limit: int = 8, guess: bool = True) -> str:
    """What a folder holds, briefly, with a guessed pattern for numbered files."""
    try:
        names = sorted(n for n in os.listdir(folder) if not n.startswith("."))
    except OSError as exc:
        return f"cannot list {folder}: {exc}"
    if not names:
        return f"the folder {folder} is empty"
    shown = ", ".join(names[:limit]) + (f", ... ({len(names)} files)"
                                        if len(names) > limit else "")
    guesses: dict[str, int] = {}
    for name in names:
        match = re.fullmatch(r"(.*?)(\d+)(\.[A-Za-z0-9]+)", name)
        if match:
            prefix, digits, ext = match.groups()
            width = f"0{len(digits)}d" if digits.startswith("0") or len(digits) > 1 else "d"
            guess = f"{prefix.replace('{', '{{').replace('}', '}}')}{{:{width}}}{ext}"
            guesses[guess] = guesses.get(guess, 0) + 1
    text = f"the folder holds {shown}"
    if guesses and guess:
        best = sorted(guesses, key=lambda g: -guesses[g])[:3]
        text += "; patterns that would match: " + ", ".join(f'"{g}"' for g in best)
    return text


def file_mode() -> int:
    """The mode a newly created file gets under the current umask (mkstemp uses 0600)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def span(pattern: str, first: int, count: int) -> str:
    return pattern.format(first) if count == 1 else \
        f"{pattern.format(first)} .. {pattern.format(first + count - 1)}"


# -- pixels ----------------------------------------------------------------------------

def to_uint8(block: Any, image: Any, port: str) -> np.ndarray:
    """An image as uint8 H x W or H x W x 3/4, for the encoders.

    uint8 passes as is; bool masks become 0/255; float images (weights in [0, 1]) are
    clipped to [0, 1] and scaled to 0..255; uint16 is kept for PNG/TIFF by the caller."""
    if not isinstance(image, np.ndarray):
        raise block.error(f"input '{port}' is a {type(image).__name__}, not an image",
                          hint="accepted: a numpy uint8 image, H x W x 3 BGR or H x W")
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[:, :, 0]
    if image.ndim not in (2, 3) or (image.ndim == 3 and image.shape[2] not in (3, 4)) \
            or image.size == 0:
        raise block.error(f"input '{port}' has shape {image.shape}, not an image",
                          hint="accepted: H x W x 3 (BGR), H x W x 4 (BGRA) or H x W (gray)")
    if image.dtype == np.uint8:
        return image
    if image.dtype == np.bool_:
        return image.astype(np.uint8) * 255
    if image.dtype.kind == "f":
        return (np.clip(np.nan_to_num(image), 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
    if image.dtype == np.uint16:
        return image
    raise block.error(f"input '{port}' has pixel type {image.dtype}",
                      hint="accepted: uint8, uint16 (PNG, TIFF), bool or float in [0, 1]")


def shape_text(shape: tuple) -> str:
    """'640x480' (W x H), with the channel count when there is one."""
    h, w = shape[:2]
    return f"{w}x{h}" + (f"x{shape[2]}" if len(shape) > 2 else "")
