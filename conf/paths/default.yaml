# datasets: the folder of the shipped datasets, the installed package metriclearn.datasets
# (the repository's top-level datasets/ in an editable install).
datasets: ${metriclearn_datasets:}
