"""Task modules: the goals and reports that belong to one kind of study (jump, pedaling, crank).

``REPORTS`` maps a ``[study] reports`` name to ``f(result, built) -> (values, units)``: the headline numbers
that a problem selects."""

from iid_pin.tasks.jump import jump_report

REPORTS = {"jump": jump_report}
