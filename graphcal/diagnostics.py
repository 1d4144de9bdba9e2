"""Diagnostics: what a calibration has to say about itself, as records rather than sentences.

A :class:`Diagnostic` carries a stable ``code`` (what kind of finding it is, for programs and for the docs), a
``severity``, the problem images it concerns and the values it quotes. Its sentence is a template: rendered with
the library's words it is :attr:`Diagnostic.message` (what ``Result.warnings`` and :class:`GraphcalWarning` hold);
rendered by :meth:`Diagnostic.format` with an image namer and an option namer it names files instead of image
indices and command-line options instead of keyword arguments. Nobody has to parse a sentence to do that.

Template fields: ``{image[k]}`` is the k-th of :attr:`Diagnostic.images`, ``{images}`` all of them, comma
separated, ``{option[KEY]}`` a calibration option (:data:`OPTION_WORDS` gives the Python words of each ``KEY``),
and any other ``{name}`` (with a format spec) a value of :attr:`Diagnostic.parameters`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from graphcal._readonly import ReadOnlyDict

__all__ = ["Diagnostic", "SEVERITIES", "OPTION_WORDS", "highest_severity"]

#: Severities, least serious first. 'info': worth knowing, the result stands; 'warning': the result is returned but
#: deserves a look; 'error': the result should not be trusted.
SEVERITIES = ("info", "warning", "error")

#: The Python words of the calibration options a diagnostic can suggest, by key (``{option[KEY]}``).
OPTION_WORDS = ReadOnlyDict(
    {
        "robust": "robust='huber'",
        "drop_outlier_images": "drop_outlier_images=True",
        "pixel_sigma": "pixel_sigma",
        "pose_sigmas": "pose_sigmas",
        "robot_noise": "robot_noise=(rad, m)",
        "refine_intrinsics": "refine_intrinsics=True",
        "max_iterations": "max_iterations",
        "pixel_noise_model": "model='pixel-noise'",
    }
)


@dataclass(frozen=True)
class Diagnostic:
    """One finding about a calibration.

    Attributes
    ----------
    code : str
        Stable identifier, e.g. ``'outlier-image'``; docs/quality.md lists them.
    severity : {'info', 'warning', 'error'}
    template : str
        The sentence with fields (module docstring); :attr:`message` renders it.
    images : tuple of int
        The problem's image indices it concerns (empty if none), in the order the template uses them.
    parameters : mapping of str to value
        The values the sentence quotes (numbers in the units the sentence states, names), for programs.
    """

    code: str
    severity: str
    template: str
    images: tuple[int, ...] = ()
    parameters: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.severity not in SEVERITIES:
            raise ValueError(f"severity must be one of {SEVERITIES}, got {self.severity!r}")
        object.__setattr__(self, "images", tuple(int(i) for i in self.images))
        object.__setattr__(self, "parameters", ReadOnlyDict(dict(self.parameters)))

    @property
    def message(self) -> str:
        """The sentence in the library's words: image indices, Python keyword arguments."""
        return self.format()

    def format(
        self,
        image_name: Callable[[int], str] | None = None,
        option_words: Mapping[str, str] | None = None,
    ) -> str:
        """The sentence for a given audience.

        Parameters
        ----------
        image_name : callable, optional
            Maps a problem image index to how the audience knows that image (a file name); default: the index.
        option_words : mapping of str to str, optional
            How the audience spells each option key (command-line options); keys it lacks keep the Python words.
        """
        namer = image_name if image_name is not None else str
        words = dict(OPTION_WORDS)
        words.update(option_words or {})
        names = _Names([namer(i) for i in self.images])
        return self.template.format_map({**self.parameters, "image": names, "images": names.joined(), "option": words})

    def as_dict(self) -> dict:
        """The record as plain JSON types: code, severity, message, images, parameters."""
        return {
            "code": self.code,
            "severity": self.severity,
            "message": self.message,
            "images": list(self.images),
            "parameters": {k: _plain(v) for k, v in self.parameters.items()},
        }


def highest_severity(diagnostics: Iterable[Diagnostic]) -> str | None:
    """The most serious severity among ``diagnostics`` ('info' < 'warning' < 'error'); None when there are none."""
    ranks = [SEVERITIES.index(d.severity) for d in diagnostics]
    return SEVERITIES[max(ranks)] if ranks else None


class _Names(list):
    def joined(self) -> str:
        return ", ".join(self)


def _plain(value: Any) -> Any:
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if hasattr(value, "tolist"):
        return value.tolist()
    return value
