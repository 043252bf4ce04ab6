"""Generation and editing with a trained four-space model: code choice (``codes``), canonical
extraction and deformation (``compose``), pictures (``render``)."""
