"""Tests for mission files and `catenary check`.

Every shipped mission must pass; every malformed file must exit 2 with one line
``error: FILE:LINE: field.path: what is wrong`` and never a traceback; missions that can be
flown but will not work as written must pass with ``warning:`` lines.
"""
