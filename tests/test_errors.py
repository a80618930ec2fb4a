"""The error types cross process boundaries intact (the benchmarks' and the dataset's
worker pools send a worker's error back to the parent by pickling it)."""

from __future__ import annotations

import pickle
from concurrent.futures import ProcessPoolExecutor

import pytest

from omnijump.errors import (
    InputFileError,
    InvalidInputError,
    OutputFileError,
    SceneFileError,
)

ERRORS = [
    InvalidInputError("d_f_m", -0.07, "a positive distance up to 3 m"),
    InputFileError("a.yaml", "boxes[1].size_m", [1.0, -2.0], "three positive sizes"),
    SceneFileError("b.yaml", "start", None, "a pose"),
    OutputFileError("/tmp/x.json", "no space left on device", 28),
]


@pytest.mark.parametrize("error", ERRORS, ids=lambda e: type(e).__name__)
def test_errors_pickle_with_their_fields_and_message(error: Exception) -> None:
    back = pickle.loads(pickle.dumps(error))
    assert type(back) is type(error)
    assert str(back) == str(error)
    assert vars(back) == vars(error)


def _raise_invalid(value: float) -> None:
    raise InvalidInputError("d_f_m", value, "a positive distance")


def test_an_error_raised_in_a_worker_reaches_the_parent_as_itself() -> None:
    with ProcessPoolExecutor(max_workers=1) as pool:
        future = pool.submit(_raise_invalid, -0.07)
        with pytest.raises(InvalidInputError, match="d_f_m: expected a positive distance"):
            future.result()
