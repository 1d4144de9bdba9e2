"""Data-set image numbers and problem image numbers.

A data set numbers its images (or pose pairs) in pairing order, all of them, whether the plate was found or not;
the problem it makes holds only the usable ones, numbered from 0: problem image ``k`` is data-set image
``used[k]`` with ``used = dataset.used_images()``. The solver and the input-pose check speak in problem numbers;
what the user sees names the data set's images. This module is the one place that translates.

(It belongs with the data sets: once ``graphcal/datasets/`` exists, :func:`image_label` and
:func:`used_image_names` are the data set's own, and the problem carries its images' names.)
"""

from __future__ import annotations

import re
from collections.abc import Sequence

__all__ = ["image_label", "used_image_names", "numbering_note", "failure_sentences", "in_dataset_numbers"]


def image_label(dataset, index: int) -> str:
    """Data-set image ``index``'s name: its file, or ``pose <index>`` for a pose pair."""
    return dataset.image_names[index] or f"pose {index}"


def used_image_names(dataset) -> list[str]:
    """Per problem image, the name of the data-set image it is (:func:`image_label`)."""
    return [image_label(dataset, i) for i in dataset.used_images()]


def numbering_note(image_names: Sequence[str]) -> str:
    """One sentence that lists which image each problem number is (the solver's warnings use them)."""
    return (
        "Image numbers in the warnings count the images used: "
        + ", ".join(f"{k} = {n}" for k, n in enumerate(image_names))
        + "."
    )


def failure_sentences(failures: Sequence) -> list[str]:
    """A warning per data-set image without a plate, naming it and its data-set number.

    Parameters
    ----------
    failures : sequence of (index, name, reason)
        ``Dataset.failures``.
    """
    return [f"No plate was found in {name} (data-set image {i}): {reason}; left out." for i, name, reason in failures]


def in_dataset_numbers(sentence: str, used: Sequence[int]) -> str:
    """An input-pose check sentence with the problem's image numbers replaced by the data set's.

    The check numbers images by their position in the list it was given: pairs ``(i,j)`` and single numbers after
    ``image`` or ``and`` become ``used[i]``.
    """

    def pair(match):
        i, j = int(match.group(1)), int(match.group(2))
        return f"({used[i]},{used[j]})"

    sentence = re.sub(r"\((\d+),(\d+)\)", pair, sentence)

    def single(match):
        i = int(match.group(2))
        return f"{match.group(1)}{used[i] if i < len(used) else i}"

    return re.sub(r"(image |and )(\d+)\b", single, sentence)
