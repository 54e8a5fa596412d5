// MathJax for the LaTeX of the pages: pymdownx.arithmatex (generic mode) wraps it in \( \)
// and \[ \] inside elements of class "arithmatex" (the hook of docs/hooks does the same for
// the Markdown cells of the tutorial notebook). Nothing outside those elements is typeset.
window.MathJax = {
  tex: {
    inlineMath: [["\\(", "\\)"]],
    displayMath: [["\\[", "\\]"]],
    processEscapes: true,
    processEnvironments: true
  },
  options: {
    ignoreHtmlClass: ".*|",
    processHtmlClass: "arithmatex"
  }
};

document$.subscribe(() => {
  MathJax.startup.output.clearCache();
  MathJax.typesetClear();
  MathJax.texReset();
  MathJax.typesetPromise();
});
