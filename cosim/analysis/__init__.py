"""Judging results: the monolithic reference, the metrics of MODEL.md section 6, the claims, physical validity."""
