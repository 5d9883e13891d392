"""What oceanlab shows of its stored figures: ``stored`` (the JSON under ``assets/results/``),
``pages`` (the generated Markdown docs), ``markdown`` (their table builders) and ``html`` (the
self-contained HTML skill report)."""
