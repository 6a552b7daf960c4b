/* The library as an (empty) Python extension module, so that `import tipover.core._engine` and
 * tools that walk the package find a module; its functions are called through ctypes
 * (core/engine.py), with plain pointers, not through the Python C API. */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

static struct PyModuleDef engine_module = {
    PyModuleDef_HEAD_INIT, "_engine", "The engine's compiled kernels (called through ctypes: tipover.core.engine).",
    -1, NULL, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__engine(void) { return PyModule_Create(&engine_module); }
