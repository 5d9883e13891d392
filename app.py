"""oceanlab home page (placeholder until the app issue lands)."""

import streamlit as st

st.set_page_config(page_title="oceanlab", layout="wide")
st.title("oceanlab")
st.write("Ocean temperature forecasts with honest confidence bounds, and glider missions.")
