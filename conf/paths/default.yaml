# root: the source checkout holding datasets/ (resolved from the installed package).
root: ${metriclearn_root:}
datasets: ${paths.root}/datasets
