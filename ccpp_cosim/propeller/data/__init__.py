"""Shipped tables of the propeller models (read at run time; made by scripts/)."""
