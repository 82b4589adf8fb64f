"""Task modules: the goals and reports that belong to one kind of study (jump, pedaling, crank)."""
