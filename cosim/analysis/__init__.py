"""Judging results: the monolithic reference, the metrics of docs/physics.md section 6, the claims, physical validity."""
