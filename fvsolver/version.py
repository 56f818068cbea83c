"""The version of fvsolver (its own module, so that every layer can import it without the
package root, which re-exports the API)."""

__version__ = "0.1.0"
