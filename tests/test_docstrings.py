"""Reading the records' documented attributes."""

from mobman_pin.common.docstrings import attribute_docs, unit
from mobman_pin.model.uncertainty import ModelUncertainty
from mobman_pin.results.metrics import TrackingMetrics


class Documented:
    """A record.

    Attributes:
        speed: How fast [m/s], written over
            two lines.
        left, right: Shared text [N m].
        plain: No unit.

    Raises:
        nothing: Not an attribute.
    """


def test_attributes_section_entries_continuations_and_shared_names():
    docs = attribute_docs(Documented)
    assert docs == {
        "speed": "How fast [m/s], written over two lines.",
        "left": "Shared text [N m].",
        "right": "Shared text [N m].",
        "plain": "No unit.",
    }
    assert unit(docs["speed"]) == "m/s" and unit(docs["plain"]) is None
    assert attribute_docs(int) == {}


def test_the_package_records():
    assert unit(attribute_docs(ModelUncertainty)["payload"]) == "kg"
    assert set(attribute_docs(TrackingMetrics)) >= {"max_abs_ex", "max_abs_ey", "rms_ex", "rms_ey", "max_abs_ez"}
