"""The projector output: a borderless full-screen window on a chosen display (pygame / SDL2).

Needs the optional extra ``sar`` (``pygame-ce``). Tested with ``SDL_VIDEODRIVER=dummy``.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from thermokit._errors import InvalidInputError

_HEADLESS_DRIVERS = ("dummy", "offscreen")


class FullscreenDisplay:
    """Show RGB frames full screen, borderless, on display ``display``.

    Parameters
    ----------
    resolution_wh : the projector's resolution (the frames' size).
    display : SDL display index (0 = the first screen).

    Raises
    ------
    InvalidInputError
        pygame missing, no such display, or the display's mode differs from the projector's
        resolution (a scaled image would land shifted on the scene).
    """

    def __init__(self, resolution_wh: tuple[int, int], display: int = 0) -> None:
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        try:
            import pygame
        except ImportError as exc:
            raise InvalidInputError(
                "the full-screen projector window needs pygame: pip install 'thermokit[sar]' "
                "(or set display: {enabled: false} and write PNG / MP4)"
            ) from exc
        self._pg: Any = pygame
        pygame.display.init()
        n = pygame.display.get_num_displays()
        if not 0 <= display < n:
            pygame.display.quit()
            raise InvalidInputError(
                f"display {display} does not exist ({n} display(s): 0 … {n - 1}): set "
                "display.display to the projector's screen"
            )
        size = tuple(pygame.display.get_desktop_sizes()[display])
        w, h = (int(v) for v in resolution_wh)
        self.driver = str(pygame.display.get_driver())
        if size == (w, h):
            flags = pygame.NOFRAME | pygame.FULLSCREEN
        elif self.driver in _HEADLESS_DRIVERS:
            flags = pygame.NOFRAME  # no real screen: a window of the projector's size
        else:
            pygame.display.quit()
            raise InvalidInputError(
                f"display {display} runs at {size[0]}x{size[1]} but the projector calibration "
                f"is {w}x{h}: set the projector's screen to its native mode (or recalibrate at "
                "this mode); a scaled picture would not land on the surfaces"
            )
        self.screen = pygame.display.set_mode((w, h), flags, display=display)
        pygame.display.set_caption("thermokit sar")
        pygame.mouse.set_visible(False)
        self.resolution_wh = (w, h)
        self.frames_shown = 0

    def show(self, image_rgb: np.ndarray) -> bool:
        """Show one frame; False when the user closed the window or pressed Esc."""
        pg = self._pg
        w, h = self.resolution_wh
        if image_rgb.shape != (h, w, 3) or image_rgb.dtype != np.uint8:
            raise InvalidInputError(
                f"frames for the display must be ({h}, {w}, 3) uint8 RGB, got "
                f"{image_rgb.shape} {image_rgb.dtype}"
            )
        surf = pg.image.frombuffer(np.ascontiguousarray(image_rgb).tobytes(), (w, h), "RGB")
        self.screen.blit(surf, (0, 0))
        pg.display.flip()
        self.frames_shown += 1
        for event in pg.event.get():
            if event.type == pg.QUIT or (event.type == pg.KEYDOWN and event.key == pg.K_ESCAPE):
                return False
        return True

    def close(self) -> None:
        self._pg.display.quit()
