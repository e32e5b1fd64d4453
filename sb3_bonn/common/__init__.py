"""Code shared by BONN and R-PG."""
