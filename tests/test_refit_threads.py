"""A refit while other threads predict: the fitted state is swapped in one assignment."""

import threading

import numpy as np

from sph3learn import ThirdDerivativeEstimator


def test_predict_during_refit_sees_the_old_or_the_new_model():
    x = np.linspace(0, 1, 400)
    est = ThirdDerivativeEstimator().fit(x, x**3)
    q = np.linspace(0.1, 0.9, 50)
    errors, results = [], []
    stop = threading.Event()

    def predict_loop():
        while not stop.is_set():
            try:
                results.append(est.predict(q))
            except Exception as exc:  # noqa: BLE001 - any error is the failure under test
                errors.append(exc)

    threads = [threading.Thread(target=predict_loop) for _ in range(3)]
    for t in threads:
        t.start()
    for k in range(4):  # refits with h="auto" (cubic, then 2 x^3, ...)
        est.fit(x, (k + 2) * x**3)
    stop.set()
    for t in threads:
        t.join()
    assert errors == []
    assert results, "the predicting threads never ran"
    # every answer is one model's: 6 (k + 1) for some refit, never a mixture
    levels = {round(float(r.mean()) / 6.0) for r in results}
    assert levels <= {1, 2, 3, 4, 5}
    for r in results:
        np.testing.assert_allclose(r, r.mean(), rtol=1e-8)
