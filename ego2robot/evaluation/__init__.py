"""Stage outputs measured, for the benchmarks and the tests.

Arrays in, figures out: against recorded ground truth (``hand_truth``, ``removal_truth``),
image measures (``image_metrics``), what is left of the person (``residuals``), contact-sheet
tiles (``sheets``). Reading clips or running models to get those arrays: the real-frame
completion protocol (``completion``), the landmarker matched to recorded hands
(``landmarks``), offline stand-ins for model files (``offline_models``). Throw-away copies of
the repository to run the workflow in (``workspace``) and a local S3 server to run it against
(``s3_server``): the two modules here that copy files and start processes."""
