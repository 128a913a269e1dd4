"""What people look at: beta sweeps, figures, the HTML report, the interactive viewer, the
planning benchmark's report and the paper's demo. Templates and scripts are package data
(``report/data``)."""
