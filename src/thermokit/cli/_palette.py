"""``thermokit palette``: false-colour thermal images (AGC + palette, optional colour bar)."""

from __future__ import annotations

import glob
import inspect
from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.console import Console
from rich.progress import Progress

from thermokit._errors import ThermokitError
from thermokit.io import ImageInfo, describe_conversions, read_thermal_image, write_image
from thermokit.thermal import (
    METHODS,
    LeptonRadiometry,
    LinearRadiometry,
    Radiometry,
    auto_range,
    colorbar,
    colorize,
    palette_lut,
    with_colorbar,
)

_LINEAR_METHODS = ("minmax", "percentile")
_GLOB_CHARS = "*?["


def _parse_range(text: str | None) -> tuple[float, float] | None:
    if text is None:
        return None
    parts = text.split(",")
    try:
        lo, hi = (float(p) for p in parts)
    except ValueError:
        raise typer.BadParameter(f"expected LO,HI (e.g. 20,40), got {text!r}") from None
    if not lo < hi:
        raise typer.BadParameter(f"LO must be smaller than HI, got {text!r}")
    return lo, hi


def _parse_radiometry(text: str | None) -> Radiometry | None:
    if text is None:
        return None
    kind, _, args = text.partition(":")
    try:
        if kind == "lepton":
            return LeptonRadiometry(float(args)) if args else LeptonRadiometry()
        if kind == "linear":
            values = args.split(",")
            if len(values) != 2:
                raise typer.BadParameter(f"expected linear:GAIN,OFFSET, got {text!r}")
            return LinearRadiometry(float(values[0]), float(values[1]))
    except (ValueError, ThermokitError) as exc:
        raise typer.BadParameter(f"{text!r}: {exc}") from None
    raise typer.BadParameter(
        f"expected lepton, lepton:RESOLUTION_K or linear:GAIN,OFFSET, got {text!r}"
    )


def _expand(patterns: list[str]) -> tuple[list[Path], list[tuple[str, str]]]:
    """Files named or matched (in order, without duplicates) and patterns matching nothing."""
    paths: dict[Path, None] = {}
    failures: list[tuple[str, str]] = []
    for pattern in patterns:
        if any(c in pattern for c in _GLOB_CHARS):
            matches = sorted(glob.glob(pattern))
            if not matches:
                failures.append((pattern, "no file matches this pattern"))
            paths.update((Path(m), None) for m in matches)
        else:
            paths[Path(pattern)] = None
    return list(paths), failures


def _colour_one(
    path: Path,
    palette: str,
    range_: tuple[float, float] | None,
    method: str,
    radiometry: Radiometry | None,
    with_bar: bool,
    infos: list[ImageInfo],
) -> np.ndarray:
    """(H, W [+ bar], 3) uint8 RGB for one image file (its conversion appended to ``infos``)."""
    image, info = read_thermal_image(path)
    infos.append(info)
    unit = "counts" if image.dtype == np.uint16 else "°C" if info.kind == "flir-rjpeg" else ""
    if radiometry is not None:
        if image.dtype != np.uint16:
            raise ThermokitError(f"--radiometry converts uint16 raw counts, this is {image.dtype}")
        image = radiometry.celsius_from_counts(image)
        unit = "°C"
    rgb = colorize(image, palette, range_=range_, method=method)
    if not with_bar:
        return rgb
    bar_range = range_ if range_ is not None else auto_range(image, method)
    if bar_range[0] == bar_range[1]:
        raise ThermokitError(
            f"image is constant ({bar_range[0]:g}): no scale to draw, pass --range LO,HI"
        )
    bar = colorbar(palette, bar_range, height_px=image.shape[0], unit=unit)
    return with_colorbar(rgb, bar)


def palette(
    images: Annotated[
        list[str],
        typer.Argument(metavar="IMAGE", help="Image files or glob patterns.", show_default=False),
    ],
    out: Annotated[
        Path,
        typer.Option("--out", "-o", help="Output folder (or a .png file for one image)."),
    ],
    palette_name: Annotated[
        str,
        typer.Option(
            "--palette",
            "-p",
            help="ironbow, white-hot, black-hot, rainbow, or any matplotlib colormap name.",
        ),
    ] = "ironbow",
    range_text: Annotated[
        str | None,
        typer.Option(
            "--range",
            metavar="LO,HI",
            help="Fixed display range in the image's units (see above); default: per image.",
        ),
    ] = None,
    method: Annotated[
        str, typer.Option("--method", help=f"AGC method: {', '.join(METHODS)}.")
    ] = "percentile",
    radiometry_text: Annotated[
        str | None,
        typer.Option(
            "--radiometry",
            metavar="lepton|lepton:RES_K|linear:GAIN,OFFSET",
            help="Convert 16-bit counts to °C first: Lepton TLinear, or °C = GAIN·counts + OFFSET.",
        ),
    ] = None,
    with_bar: Annotated[
        bool,
        typer.Option("--colorbar", help="Append a labelled colour bar (minmax / percentile only)."),
    ] = False,
) -> None:
    """Colour thermal images with a palette and write them as RGB PNGs.

    IMAGE may be files or glob patterns (quote them: 'frames/*.png'). Each image is written as
    OUT/<stem>_<palette>.png; with a single image, an OUT ending in .png is the file itself.

    Units of --range and of the colour bar labels: grey levels for 8-bit images, raw counts for
    16-bit images; with --radiometry, 16-bit counts are first converted to °C and --range is
    in °C. False-colour inputs are first turned back into grey (a known palette inverted,
    otherwise luma; the conversion is printed). Unreadable images are skipped and listed at
    the end; the exit code is 1 only when no image could be written.
    """
    range_ = _parse_range(range_text)
    radiometry = _parse_radiometry(radiometry_text)
    if method not in METHODS:
        raise typer.BadParameter(f"expected one of {', '.join(METHODS)}", param_hint="--method")
    try:
        palette_lut(palette_name)
    except ThermokitError as exc:
        raise typer.BadParameter(str(exc), param_hint="--palette") from None
    if with_bar and method not in _LINEAR_METHODS:
        raise typer.BadParameter(
            f"{method} maps values non-linearly, so a labelled bar would be wrong: "
            "use --method percentile or minmax with --colorbar",
            param_hint="--colorbar",
        )

    paths, failures = _expand(images)
    n_inputs = len(paths) + len(failures)
    single_file = len(paths) == 1 and len(images) == 1 and out.suffix.lower() == ".png"
    if not single_file and out.is_file():
        raise typer.BadParameter(
            f"{out} is a file; give a folder for several images", param_hint="--out"
        )

    console = Console()
    written: dict[Path, Path] = {}
    infos: list[ImageInfo] = []
    with Progress(console=console, transient=True, disable=len(paths) < 2) as progress:
        task = progress.add_task("colouring", total=len(paths))
        for path in paths:
            target = out if single_file else out / f"{path.stem}_{palette_name}.png"
            try:
                if target in written:
                    raise ThermokitError(f"same output name as {written[target]}: not overwritten")
                rgb = _colour_one(path, palette_name, range_, method, radiometry, with_bar, infos)
                write_image(target, rgb)
                written[target] = path
            except ThermokitError as exc:
                failures.append((str(path), str(exc)))
            progress.advance(task)

    where = out if single_file else f"{out}/"
    conversions = describe_conversions(infos)
    if conversions is not None:
        console.print(conversions, highlight=False, markup=False)
    console.print(f"wrote {len(written)} image(s) to {where}", highlight=False)
    if failures:
        console.print(f"[yellow]skipped {len(failures)} of {n_inputs}:[/]", highlight=False)
        for name, reason in failures:
            console.print(f"  {name}: {reason}", highlight=False, markup=False)
    if not written:
        raise typer.Exit(code=1)


def _reflowed(doc: str) -> str:
    """A docstring's paragraphs as single lines (the terminal wraps them, not the source)."""
    paragraphs = inspect.cleandoc(doc).split("\n\n")
    return "\n\n".join(" ".join(p.split()) for p in paragraphs)


def register(app: typer.Typer) -> None:
    """Add ``thermokit palette`` to the application."""
    app.command("palette", help=_reflowed(palette.__doc__ or ""))(palette)
