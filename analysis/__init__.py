"""Analysis of BallastDEM run files (reads run files only; never imports `ballast`)."""
